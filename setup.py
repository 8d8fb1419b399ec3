"""cassie-suite: a dm_control suite for Cassie, a recurrent PPO agent and infant-style protocols."""
from setuptools import find_packages, setup

setup(
    name="cassie-suite",
    version="0.1.0",
    description="dm_control suite for the Cassie biped, recurrent PPO (JAX/Haiku), and "
                "infant-locomotion test protocols.",
    python_requires=">=3.10",
    packages=find_packages(include=["cassie_suite*", "agents*", "protocols*"]),
    package_data={"cassie_suite": ["walkers/assets/*.xml"]},
    install_requires=[
        "numpy==2.4.6",
        "mujoco==4.0.1",
        "dm-control==1.0.52",
        "dm-env==1.6",
        "jax==0.10.2",
        "jaxlib==0.10.2",
        "dm-haiku==0.0.17",
        "optax==0.2.9",
        "rlax==0.1.9",
        "chex==0.1.92",
        "matplotlib==3.11.2",
        # protocols.psychometric fits with it (jax and dm-control need it too).
        "scipy==1.17.1",
    ],
    extras_require={
        # The Ray executors' tests run in CI, so the test install has Ray.
        "test": ["pytest==9.2.0", "ray==2.60.1"],
        # `--executor ray` of protocols.run and agents.train (docs/cluster.md).
        "ray": ["ray==2.60.1"],
        # Only tools/import_framework_policy.py reads torch checkpoints.
        "import": ["torch==2.13.0"],
        # Only `python -m protocols.replay --video` writes MP4s (imageio-ffmpeg ships ffmpeg).
        "video": ["imageio==2.38.1", "imageio-ffmpeg==0.8.1"],
    },
)
