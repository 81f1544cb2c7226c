"""Synthetic scenes (learners.synthetic): the offline success@k of a model's ranked proposals under the
synthetic rule, scored like the closed-loop evaluation."""

from __future__ import annotations

import math

import pytest

from learners.model.network import GraspProposal
from learners.synthetic import SyntheticObject, synthetic_scenes, synthetic_success, synthetic_success_at

BAR = SyntheticObject("bar", (200, 40, 40), grasp_axis="short")


class RankedProposals:
    """A stand-in model whose ranked proposals per scene are given as (at the bar's centre, else at the image
    corner; across its short side, else along it): only (True, True) succeeds under the synthetic rule."""

    def __init__(self, scenes, plans: list[list[tuple[bool, bool]]]) -> None:
        self.proposals = []
        for scene, plan in zip(scenes, plans):
            u, v = scene.centre
            across = scene.phi + math.pi / 2
            self.proposals.append(
                [
                    GraspProposal(
                        u=u if on else 0.5,
                        v=v if on else 0.5,
                        theta=across if good else scene.phi,
                        confidence=1.0,
                        row=0,
                        col=0,
                    )
                    for on, good in plan
                ]
            )

    def propose_rgbd(self, rgb, depth, top_k):
        assert len(rgb) == len(depth) == len(self.proposals)
        return [props[:top_k] for props in self.proposals]


def test_synthetic_success_at_k_counts_the_first_good_proposal_within_k():
    scenes = synthetic_scenes(BAR, 4, image_size=32, seed=0)
    good, along, off = (True, True), (True, False), (False, True)
    # First success at rank 1, 2, 4 and never.
    model = RankedProposals(
        scenes, [[good, off, off, off], [along, good, off, off], [off, along, off, good], [off, along, off, along]]
    )
    assert [synthetic_success_at(model, scenes, k) for k in (1, 2, 3, 4)] == pytest.approx([0.25, 0.5, 0.5, 0.75])
    assert synthetic_success(model, scenes, 4) == pytest.approx([0.25, 0.5, 0.5, 0.75])  # one pass for every k
