"""h5gym's built-in motion plugins, one file each, installed as the package ``h5gym_plugins``.

Each file defines one :class:`~h5gym.motion.plugin.MotionPlugin` and is registered in
``pyproject.toml`` under the entry-point group ``h5gym.motions``; a new motion type is a new file
here plus one entry-point line (or, outside h5gym, a file in a directory of ``H5GYM_PLUGIN_PATH``).
"""
