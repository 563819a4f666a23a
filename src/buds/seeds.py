"""Seed ranges, in one place: every training collection draws below ``EVAL_SEED_BASE``; evaluation above it.

Each collection kind has its own block of 10,000 seeds, so datasets of different kinds never share a scene.
"""

COLLECT_SEED_BASE = {
    "acting": 0,
    "acting_40": 0,  # the 40-demo set extends the 20-demo one with the next seeds
    "keypoint": 10_000,
    "grasp": 20_000,
    "restab": 30_000,
    "stabilizer": 40_000,
    "bimanual": 50_000,
    "keypoint_heldout": 60_000,  # held-out images for the keypoint benchmark
}
EVAL_SEED_BASE = 100_000  # evaluation seeds: buds.evaluation.seeds
