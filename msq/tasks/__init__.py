"""Generation tasks on a trained bundle (`msq.transformer_io.Generator`): text-to-motion,
pelvis trajectory control, inpainting, re-harmonisation of compositions and text-based editing.
Each is a function here and an `msq` verb (msq/tasks/cli.py)."""

from msq.tasks.common import TaskError
from msq.tasks.control import control
from msq.tasks.edit import edit
from msq.tasks.generate import generate, generate_ids
from msq.tasks.inpaint import inpaint, reharmonise

__all__ = ["TaskError", "control", "edit", "generate", "generate_ids", "inpaint", "reharmonise"]
