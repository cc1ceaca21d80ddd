"""Scoring a motion in a scene (HUMANISE / afford-motion figures) on the capsule body proxy:
`hsi.scoring.scorer` (the figures, the `scorer` plugins, `hsi score`) and
`hsi.scoring.body_proxy` (the capsules and their signed distance)."""
