"""The motion-task table: text-to-motion, trajectory control, inpainting and editing, one
markdown document and one JSON; the same as `msq evaluate-tasks`.

    python tools/eval_motion_tasks.py checkpoint=checkpoints/msq-t2m \
        edit_checkpoint=checkpoints/msq-edit out=outputs/eval/motion_tasks threads=1

Overrides as configs/eval/tasks.yaml; the logic is msq.eval.tasks (importable, tested).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from msq.eval.tasks import main  # noqa: E402

if __name__ == "__main__":
    main(sys.argv[1:])
