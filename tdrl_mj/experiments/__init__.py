"""The experiment harness of TDRL_SPEC §11: tasks and splits, the episode runner, metrics,
the results store, executors (local processes or Ray), sweeps and the `run` command.

Import the submodules directly (`tdrl_mj.experiments.runner`, `.sweep`, ...): this package
imports nothing itself, so `tdrl-mj --help` does not pay for scipy.

    tasks     Task ids (M9-s0012-T), paired run slots, train/held-out families
    runner    run_episode / run_task → EpisodeRecord / RunRecord
    metrics   first-episode ratio, near-optimal, IQM, stratified bootstrap, P(X < Y)
    store     one directory per sweep: manifest.json + runs/<method>/<task_id>.json
    executor  LocalExecutor (spawned processes), RayExecutor
    sweep     plan / run_sweep / summaries
    cli_run   `tdrl-mj run`
"""
