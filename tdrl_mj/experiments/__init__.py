"""Orchestration above the agents (thesis §4.11): tasks and splits, the one runner, prior
training, metrics, the results store, executors (local processes or Ray), sweeps, the
reproduction, video jobs and the end-to-end benches. The command layer (`tdrl_mj.cli`) sits on
top of it.

Import the submodules directly (`tdrl_mj.experiments.runner`, `.sweep`, ...): this package
imports nothing itself.

    tasks         Task ids (M9-s0012-T, mymap-3fa9c1-s0002-N), paired run slots, splits
    runner        start_run / AgentRun / run_episode / run_task → EpisodeRecord / RunRecord
    training      the priors learned from solved training tasks (flat Q(λ), then TDRL)
    metrics       first-episode ratio, near-optimal, IQM, stratified bootstrap, P(X < Y)
    store         ResultsStore: manifest.json + runs/<method>/<task_id>.json
    executor      LocalExecutor (spawned processes), RayExecutor
    sweep         plan / run_sweep / summaries; filming: the same runs, some episodes filmed
    reproduce     the thesis's experiments end to end (repro_stats, _figures, _maps, _report)
    video         train, then film one episode (`tdrl-mj video`)
    bench_agent   harness overhead; bench_render: one filmed episode, then render timings
"""
