"""cassie-suite: a dm_control suite for Cassie, a recurrent PPO agent and infant-style protocols."""
from setuptools import find_packages, setup

RAY = ["ray>=2.60,<3"]
# shimmy's dm-control extra brings what its wrapper imports (imageio, h5py);
# Gymnasium from 1.0, shimmy 2's own floor.
GYM = ["shimmy[dm-control]>=2.0,<3", "gymnasium>=1.0,<2"]
# questplus releases by year (2023.1): the next year's may break.
QUEST = ["questplus>=2023.1,<2024"]

setup(
    name="cassie-suite",
    version="0.1.0",
    description="dm_control suite for the Cassie biped, recurrent PPO (JAX/Haiku), and "
                "infant-locomotion test protocols.",
    python_requires=">=3.10",
    packages=find_packages(include=["cassie_suite*", "agents*", "protocols*"]),
    package_data={"cassie_suite": ["walkers/assets/*.xml"]},
    # Ranges, so that the package installs beside others: at least the
    # release CI tests (numpy: 2.0, jax's own floor), below the next major
    # release (the next minor one for 0.x packages, whose minor releases may
    # break). The exact versions CI tests: constraints.txt
    # (pip install -c constraints.txt -e ".[test]").
    install_requires=[
        "numpy>=2.0,<3",
        "mujoco>=4.0,<5",
        "dm-control>=1.0.52,<2",
        "dm-env>=1.6,<2",
        "jax>=0.10.1,<0.11",
        "jaxlib>=0.10.1,<0.11",
        "dm-haiku>=0.0.17,<0.1",
        "optax>=0.2.9,<0.3",
        "rlax>=0.1.9,<0.2",
        "chex>=0.1.92,<0.2",
        "matplotlib>=3.11,<4",
        # protocols.analysis.psychometric fits with it (jax and dm-control need it too).
        "scipy>=1.17,<2",
    ],
    extras_require={
        # The Ray executors' and the Gymnasium wrapper's tests run in CI, so
        # the test install has Ray, shimmy and Gymnasium, and questplus
        # (tests/test_quest.py); pytest-xdist runs the test files on every core.
        "test": ["pytest>=9.0,<10", "pytest-xdist>=3.5,<4"] + RAY + GYM + QUEST,
        # `--executor ray` of protocols.run and agents.train (docs/cluster.md).
        "ray": RAY,
        # Every task as a Gymnasium environment through shimmy's
        # DmControlCompatibilityV0 (tests/test_gym.py).
        "gym": GYM,
        # `--procedure quest` of protocols.run and the 'quest' rows of
        # protocols.analyze (QUEST+, protocols/trials/quest.py).
        "quest": QUEST,
        # Only tools/import_framework_policy.py reads torch checkpoints.
        "import": ["torch>=2.13,<3"],
        # Only `python -m protocols.replay --video` writes MP4s (imageio-ffmpeg ships ffmpeg).
        "video": ["imageio>=2.38,<3", "imageio-ffmpeg>=0.8.1,<0.9"],
    },
)
