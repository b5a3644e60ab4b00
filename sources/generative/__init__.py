"""Generated motion as SkillMotion assets: a generative model is a motion source like a dataset.

Any callable ``(label, n, seed) -> motions`` is a generator
(:mod:`~skillmotion_sources.generative.generator`); the built-in one
(:mod:`~skillmotion_sources.generative.diffusion`) samples a small label-conditioned motion
diffusion model committed under ``models/`` (an ONNX denoiser and its card) with
onnxruntime and numpy, in the per-frame representation of
:mod:`~skillmotion_sources.generative.features`. :mod:`~skillmotion_sources.generative.assets` turns motions
into assets and gates them, :mod:`~skillmotion_sources.generative.convert` writes a generated set
into a library through :mod:`skillmotion_sources.source_intake`, and ``skillmotion generate``
(:mod:`~skillmotion_sources.generative.cli`) is the command. Training
(:mod:`~skillmotion_sources.generative.train`, ``python -m skillmotion_sources.generative.train``) needs the
``gen`` extra (torch) and is not imported here.

Importing this package loads neither torch nor MuJoCo, so sampling runs where only
onnxruntime is installed; levelling a sample onto the floor loads MuJoCo's forward
kinematics when it runs.
"""

from skillmotion_io.checksums import file_sha256
from skillmotion_sources.generative.assets import (
    CONVERTER,
    SOURCE_KIND,
    admit_generated,
    as_generator,
    asset_id,
    generate_assets,
    to_asset,
)
from skillmotion_sources.generative.convert import convert_generated, generate_labels, run_admit_job
from skillmotion_sources.generative.diffusion import (
    CARD_FILE,
    CARD_FORMAT,
    DEFAULT_MODEL_DIR,
    DiffusionGenerator,
    cosine_alphas_cumprod,
    ddim_timesteps,
    load_diffusion,
)
from skillmotion_sources.generative.features import (
    FEATURE_NAMES,
    NUM_FEATURES,
    decode_motion,
    encode_motion,
    mirror_features,
    trajectory_features,
)
from skillmotion_sources.generative.generator import (
    CallableGenerator,
    GeneratedMotion,
    Generator,
    GeneratorInfo,
)

__all__ = ["CARD_FILE", "CARD_FORMAT", "CONVERTER", "DEFAULT_MODEL_DIR", "FEATURE_NAMES", "NUM_FEATURES",
           "SOURCE_KIND", "CallableGenerator", "DiffusionGenerator", "GeneratedMotion", "Generator",
           "GeneratorInfo", "admit_generated", "as_generator", "asset_id", "convert_generated",
           "cosine_alphas_cumprod", "ddim_timesteps", "decode_motion", "encode_motion", "file_sha256",
           "generate_assets", "generate_labels", "load_diffusion", "mirror_features", "run_admit_job",
           "to_asset", "trajectory_features"]
