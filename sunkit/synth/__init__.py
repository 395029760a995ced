"""Synthetic RGB-D sunflower scenes with exact ground truth.

``generate_dataset`` writes a dataset in the data contract; ``synthesize_plant`` renders one plant
in memory; ``preview`` draws colour, depth and labels of one capture side by side (plotly).
"""

from sunkit.synth.camera import PRESETS, CameraPreset
from sunkit.synth.head import HeadParams
from sunkit.synth.preview import preview
from sunkit.synth.profiles import PROFILES, Profile
from sunkit.synth.sensor import DepthSensor, axial_noise_rms_mm
from sunkit.synth.writer import generate_dataset, synthesize_plant

__all__ = [
    "PRESETS",
    "PROFILES",
    "CameraPreset",
    "DepthSensor",
    "HeadParams",
    "Profile",
    "axial_noise_rms_mm",
    "generate_dataset",
    "preview",
    "synthesize_plant",
]
