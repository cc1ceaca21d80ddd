"""`hsi demo`, the main job on the default input: `hsi.demo.run` (the stages and the summary) and
`hsi.demo.tasks` (the motion-tasks stage)."""
