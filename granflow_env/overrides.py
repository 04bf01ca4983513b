"""Per-episode scene overrides: ``reset(options=...)`` changes scene fields for one episode,
through the one scene-override function of granflow (:mod:`solvers.overrides`)."""

from solvers.overrides import SceneOverrideError, override_scene

__all__ = ["SceneOverrideError", "override_scene"]
