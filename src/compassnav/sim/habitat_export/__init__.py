"""compassnav's procedural houses as a habitat-sim scene dataset (HM3D v0.2 layout) with
habitat-lab ObjectNav episodes: ``compassnav sim export-scene`` (:mod:`.dataset`)."""

from compassnav.sim.habitat_export.dataset import (
    MANIFEST,
    ExportedScene,
    ExportReport,
    dataset_config,
    export_scenes,
    scene_folder,
    scene_stem,
)
from compassnav.sim.habitat_export.geometry import (
    HABITAT_FROM_COMPASSNAV,
    from_habitat_frame,
    to_habitat_frame,
)
from compassnav.sim.habitat_export.semantic import (
    instance_color,
    read_semantic_colors,
    read_semantic_txt,
)

__all__ = [
    "HABITAT_FROM_COMPASSNAV",
    "MANIFEST",
    "ExportReport",
    "ExportedScene",
    "dataset_config",
    "export_scenes",
    "from_habitat_frame",
    "instance_color",
    "read_semantic_colors",
    "read_semantic_txt",
    "scene_folder",
    "scene_stem",
    "to_habitat_frame",
]
