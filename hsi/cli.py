"""The `hsi` command: `hsi VERB key=value ...` (hydra overrides)."""

from __future__ import annotations

import sys

from msq.config import Command, main_for


def _demo(overrides: list[str]) -> None:
    from hsi.demo.run import main

    main(overrides)


COMMANDS = {
    "generate": Command("a scene and a sentence -> motion in the scene: scene=... text=\"...\" "
                        "out=DIR (configs/hsi_generate.yaml)",
                        lambda o: __import__("hsi.generate_cmd", fromlist=["main"]).main(o)),
    "demo": Command("run the main job on the default input (configs/demo.yaml)", _demo),
    "score": Command("HUMANISE figures of a motion in a scene (configs/score.yaml)",
                     lambda o: __import__("hsi.scoring.score_cmd", fromlist=["main"]).main(o)),
    "render": Command("render a motion in a scene to MP4/GIF/PNG (configs/render/default.yaml)",
                      lambda o: __import__("hsi.render.renderer", fromlist=["main"]).main(o)),
    "synth": Command("HUMANISE-style synthetic dataset (configs/synth/default.yaml)",
                     lambda o: __import__("hsi.synth.dataset", fromlist=["main"]).main(o)),
}


def main(argv: list[str] | None = None) -> int:
    return main_for("hsi", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
