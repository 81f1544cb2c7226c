"""The grasp network and what it learns from: GraspNet (network), its checkpoints (checkpoint), grid targets and the
loss (loss), torch data over the grasp store (data) and visual features for image recognition (visual).
"""

from learners.model.checkpoint import (
    CHECKPOINT_EXPECTED, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, Checkpoint, CheckpointError, EWCState,
    NonFiniteWeightsError, TaskRecord, check_state_dict, load_backbone, load_checkpoint, load_model, load_weights,
    save_checkpoint, trained_datasets, trained_objects
)
from learners.model.data import (
    AUGMENTATIONS, GraspSceneDataset, SceneRef, SceneSample, StoreScene, augmentation_name, collate_scenes,
    load_task_data, make_loader, mirror, rotate90, rotate_about_centre, scenes_in_store, split_by_scene
)
from learners.model.loss import (
    CONFIDENCE_LOSSES, GridTargets, LOSS_TERMS, LossWeights, binned_confidence_loss, build_targets, grasp_loss,
    stack_targets
)
from learners.model.network import (
    Backbone, ConvHead, DEFAULT_DEPTH_SCALE, FCCHead, GraspNet, GraspNetConfig, GraspProposal, GridPrediction, HEADS,
    RGB_MEAN, RGB_STD, THETA_ENCODINGS, angle_bin_of, decode_grid, dihedral_prediction, pixel_to_cell,
    prediction_to_proposals, preprocess_rgbd, proposals_to_actions
)
from learners.model.visual import (
    RecognitionData, RecognitionNet, VisualTrainConfig, describe, graspnet_with_backbone, load_recognition_data,
    train_recognition
)

__all__ = [
    "AUGMENTATIONS", "Backbone", "CHECKPOINT_EXPECTED", "CHECKPOINT_FORMAT", "CHECKPOINT_VERSION",
    "CONFIDENCE_LOSSES", "Checkpoint", "CheckpointError", "ConvHead", "DEFAULT_DEPTH_SCALE", "EWCState",
    "FCCHead", "GraspNet", "GraspNetConfig", "GraspProposal", "GraspSceneDataset", "GridPrediction",
    "GridTargets", "HEADS", "LOSS_TERMS", "LossWeights", "NonFiniteWeightsError", "RGB_MEAN", "RGB_STD",
    "RecognitionData", "RecognitionNet", "SceneRef", "SceneSample", "StoreScene", "THETA_ENCODINGS",
    "TaskRecord", "VisualTrainConfig", "angle_bin_of", "augmentation_name", "binned_confidence_loss",
    "build_targets", "check_state_dict", "collate_scenes", "decode_grid", "describe", "dihedral_prediction",
    "grasp_loss", "graspnet_with_backbone", "load_backbone", "load_checkpoint", "load_model",
    "load_recognition_data", "load_task_data", "load_weights", "make_loader", "mirror", "pixel_to_cell",
    "prediction_to_proposals", "preprocess_rgbd", "proposals_to_actions", "rotate90", "rotate_about_centre",
    "save_checkpoint", "scenes_in_store", "split_by_scene", "stack_targets", "train_recognition",
    "trained_datasets", "trained_objects"
]
