"""The learner scripts' command-line options: how a network ranks its proposals, the closed-loop evaluation on
held-out scenes, the torch threads. (How every script reports errors, and the worker pool's options, are
:mod:`grasp_env.cli`'s.)"""

from __future__ import annotations

from argparse import ArgumentParser, Namespace

from grasp_env.cli import require_at_least


def add_symmetries_argument(parser: ArgumentParser) -> None:
    """``--symmetries``: rank by the network's outputs averaged over the image's 8 symmetries.

    :param parser: the script's parser, given the option.
    """
    parser.add_argument(
        "--symmetries",
        action="store_true",
        help="average the network's outputs over the image's 8 symmetries (test-time augmentation)",
    )


def add_threads_argument(parser: ArgumentParser, default: int | None = 1) -> None:
    """``--threads``: the torch threads of this process.

    :param parser: the script's parser, given the option.
    :param default: its default (None: the config's).
    """
    parser.add_argument("--threads", type=int, default=default, help="torch threads of this process")


def add_proposal_arguments(parser: ArgumentParser) -> None:
    """How a network's top-k proposals are ranked (``learners.evaluation.closed_loop.proposal_options``):
    ``--symmetries``, ``--min-distance``, ``--min-angle`` (the best preset's evaluation: ``--symmetries
    --min-distance 3 --min-angle 30``).

    :param parser: the script's parser, given the options.
    """
    add_symmetries_argument(parser)
    parser.add_argument(
        "--min-distance",
        type=float,
        default=0.0,
        metavar="PX",
        help="distinct proposals: drop one within PX pixels of a better one (0: plain top-k)",
    )
    parser.add_argument(
        "--min-angle",
        type=float,
        metavar="DEG",
        help="with --min-distance: only when also turned by less than DEG degrees from it",
    )


def add_heldout_arguments(parser: ArgumentParser, seed_help: str = "evaluation seed (held-out scenes)") -> None:
    """The options of a closed-loop evaluation on held-out scenes: ``--scenes``, ``--proposals``, ``--seed``,
    ``--robot``, ``--threads`` and the proposal ranking's (:func:`add_proposal_arguments`).

    :param parser: the script's parser, given the options.
    :param seed_help: the help of ``--seed``.
    """
    parser.add_argument("--scenes", type=int, default=50, help="held-out scenes per object")
    parser.add_argument("--proposals", type=int, default=4, help="k: proposals tried per scene")
    parser.add_argument("--seed", type=int, default=1, help=seed_help)
    parser.add_argument("--robot", default="gripper", choices=["gripper", "ur10"])
    add_threads_argument(parser)
    add_proposal_arguments(parser)


def require_heldout_arguments(args: Namespace) -> None:
    """Refuse counts out of range among the options of :func:`add_heldout_arguments` and ``--workers``.

    :param args: the parsed options.
    :raises grasp_env.errors.UserError: naming the first option out of range.
    """
    require_at_least(1, scenes=args.scenes, proposals=args.proposals, threads=args.threads)
    require_at_least(0, workers=args.workers)
