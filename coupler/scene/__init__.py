"""Scenes: TOML files that say what to simulate, validated into plain dataclasses."""
from .load import apply_overrides, build_scene, builtin_scenes, load_scene, resolve_scene_path
from .model import Material, Scene, SceneError, Spheres, Walls

__all__ = ["Material", "Scene", "SceneError", "Spheres", "Walls", "apply_overrides", "build_scene",
           "builtin_scenes", "load_scene", "resolve_scene_path"]
