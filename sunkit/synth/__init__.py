"""Synthetic RGB-D sunflower scenes with exact ground truth.

``generate_dataset`` writes a dataset in the data contract (``data_manifests/CONTRACT.md``);
``synthesize_plant`` renders one plant in memory; ``write_crop_set`` renders side-view zoom crops
for the disc-edge model (:mod:`sunkit.synth.crops`). The preview figure of a capture is
:func:`sunkit.plots.plot_capture_preview`.
"""

from sunkit.synth.camera import PRESETS, CameraPreset
from sunkit.synth.crops import CropSpec, write_crop_set
from sunkit.synth.head import HeadParams
from sunkit.synth.profiles import PROFILES, Profile
from sunkit.synth.sensor import DepthSensor, axial_noise_rms_mm
from sunkit.synth.writer import generate_dataset, synthesize_plant

__all__ = [
    "PRESETS",
    "PROFILES",
    "CameraPreset",
    "CropSpec",
    "DepthSensor",
    "HeadParams",
    "Profile",
    "axial_noise_rms_mm",
    "generate_dataset",
    "synthesize_plant",
    "write_crop_set",
]
