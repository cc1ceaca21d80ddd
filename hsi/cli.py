"""The `hsi` command: `hsi VERB key=value ...` (hydra overrides)."""

from __future__ import annotations

import sys

from msq.verbs import Command, Keys, main_for


def _demo(overrides: list[str]) -> None:
    from hsi.demo.run import main

    main(overrides)


def _render_keys() -> list[Keys]:
    from hsi.render.config import _Root
    from hsi.render.renderer import RenderCommand

    return [Keys(RenderCommand, title="command keys"),
            Keys(_Root, "render/default", root="render",
                 title="render options (also as render.KEY)")]


def _synth_keys() -> list[Keys]:
    from hsi.synth.config import Preset, _Root

    return [Keys(Preset, title="preset"),
            Keys(_Root, "synth/default", root="synth", title="keys (also as synth.KEY)")]


def _evaluate_keys() -> list[Keys]:
    from hsi.evaluate.cmd import CompareConfig, MergeConfig
    from hsi.evaluate.run import EvaluateConfig
    return [Keys(EvaluateConfig, "hsi_evaluate", title="keys"),
            Keys(MergeConfig, "hsi_evaluate_merge", title="evaluate merge"),
            Keys(CompareConfig, "hsi_evaluate_compare", title="evaluate compare")]


COMMANDS = {
    "evaluate": Command("a generator over a benchmark's cases -> the HUMANISE table: data=DIR "
                        "generator=... out=DIR [shard=i/n workers=N executor=ray]; also "
                        "`evaluate merge inputs=[...]` and `evaluate compare a= b=` "
                        "(configs/hsi_evaluate.yaml)",
                        lambda o: __import__("hsi.evaluate.cmd", fromlist=["main"]).main(o),
                        _evaluate_keys),
    "affordance": Command("stage 1's map of a scene for a sentence: scene=... text=\"...\" "
                          "out=MAP.npz [render=MAP.png] (configs/hsi_affordance.yaml)",
                          lambda o: __import__("hsi.affordance_cmd", fromlist=["main"]).main(o),
                          lambda: Keys(__import__("hsi.affordance_cmd", fromlist=["main"])
                                       .AffordanceCommandConfig, "hsi_affordance")),
    "generate": Command("a scene and a sentence -> motion in the scene: scene=... text=\"...\" "
                        "out=DIR (configs/hsi_generate.yaml)",
                        lambda o: __import__("hsi.generate_cmd", fromlist=["main"]).main(o),
                        lambda: Keys(__import__("hsi.generate_cmd", fromlist=["main"])
                                     .GenerateSceneConfig, "hsi_generate")),
    "demo": Command("run the main job on the default input (configs/demo.yaml)", _demo,
                    lambda: Keys(__import__("hsi.demo.run", fromlist=["main"]).DemoConfig,
                                 "demo")),
    "score": Command("HUMANISE figures of a motion in a scene (configs/score.yaml)",
                     lambda o: __import__("hsi.scoring.score_cmd", fromlist=["main"]).main(o),
                     lambda: Keys(__import__("hsi.scoring.score_cmd", fromlist=["main"])
                                  .ScoreCommandConfig, "score")),
    "render": Command("render a motion in a scene to MP4/GIF/PNG (configs/render/default.yaml)",
                      lambda o: __import__("hsi.render.renderer", fromlist=["main"]).main(o),
                      _render_keys),
    "synth": Command("HUMANISE-style synthetic dataset (configs/synth/default.yaml)",
                     lambda o: __import__("hsi.synth.dataset", fromlist=["main"]).main(o),
                     _synth_keys),
}


def main(argv: list[str] | None = None) -> int:
    return main_for("hsi", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
