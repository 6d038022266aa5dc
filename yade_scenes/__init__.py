"""YADE scenes for the DEM cross-check of salt_core's collision model.

- :mod:`yade_scenes.spec` — ``SceneSpec``, ``ContactLaw``, ``BedSphere``, ``StopRules``: what a scene holds, validated,
  with its JSON form.
- :mod:`yade_scenes.calibrate` — ViscElMat ``en`` for a target restitution (clipped-oscillator inversion) and ``et``
  for a target Walton β0 (measured β(et) tables, shipped in ``et_calibration.json``).
- :mod:`yade_scenes.export` — bed entry fields (sector, state at entry, parameters) → SceneSpec with a margin ring;
  scene files.
- :mod:`yade_scenes.scene_script` — the script YADE runs (its own Python 3.11, numpy 1.24, no numba).
- :mod:`yade_scenes.runner` — the launcher: clean environment, parallel processes, time-outs, crash isolation.
- :mod:`yade_scenes.commands` — the ``yade-export`` and ``yade-run`` sub-commands.

Nothing here imports yade: YADE only ever runs as a subprocess. Modules import salt_core lazily where they need it.
"""
