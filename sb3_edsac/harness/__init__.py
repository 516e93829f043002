"""The experiment harness: everything that runs, compares and ships the algorithms, on top of the plugin.

The plugin (``sb3_edsac.dsac``, ``edsac``, ``encoders``, the presets, wrappers, schedules, toy envs and the deployable
module) is what a user of the algorithms imports; it never imports this package nor ``edsac_envs``. The harness
imports both:

- :mod:`~sb3_edsac.harness.zoo`: rl_zoo3 integration (``sb3-edsac train`` / ``enjoy``), run folders and records;
- :mod:`~sb3_edsac.harness.grid`: Ray grids of zoo runs;
- :mod:`~sb3_edsac.harness.analysis`: tidy tables, intervals and the paper's comparison plots;
- :mod:`~sb3_edsac.harness.evaluation`: the behaviour protocol, fixed-seed evaluation, disturbances, reports;
- :mod:`~sb3_edsac.harness.export`: export with parity checks against the trained model;
- :mod:`~sb3_edsac.harness.main_job`: ``make run``;
- :mod:`~sb3_edsac.harness.cli`: the ``sb3-edsac`` command.
"""
