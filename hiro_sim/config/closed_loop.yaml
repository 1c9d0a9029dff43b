# Defaults of `ros2 run hiro_sim closed_loop` (hiro_sim.closed_loop_node.ClosedLoopConfig validates them).
# Runs on simulated time (override with -p use_sim_time:=false). Start the sim with the same time_mode as `mode`.
closed_loop:
  ros__parameters:
    use_sim_time: true             # episode timing follows the simulator's /clock
    mode: lockstep                 # lockstep (deterministic; sim time_mode:=lockstep) | realtime (sim time_mode:=realtime)
    checkpoint: ""                 # a checkpoint written by `train`, for every task without a task_checkpoints entry
    task_checkpoints: [""]         # one model per task: ["cup=RUN/cup/best.pt", ...]; [""] = none
    tasks: [foam_grasp, cup, wire_ball, foam_rotate, faucet]   # the paper's BC tasks
    episodes_per_task: 3           # N episodes per task (and per label)
    seed: 1001                     # episode seeds: seed * 10000 + 100 * task_number + episode + 1
    output_dir: "closed_loop_results"  # success.md / .csv / .png, episodes.csv, policy.log
    baseline: true                 # also score `baselines` on the same seeds
    baselines: [never_step]        # a subset of never_step, replay, wearer (hiro_sim.closed_loop_baselines)
    demonstrations: ""             # replay: a folder of recorded demonstration bags (the nearest is replayed)
    threshold: 0.5                 # passed to the policy node
    num_threads: 1                 # passed to the policy node (torch threads)
    command_rate_hz: 50.0          # realtime: rail/command per simulated second (from hiro_sim.rail_profile)
    settle_s: 0.3                  # realtime: simulated seconds after select_task before the episode starts
    service_timeout_s: 10.0        # wall seconds for the sim to answer (and to appear); a killed sim aborts after it
    policy_start_timeout_s: 90.0   # wall seconds for the policy node to load its checkpoint
    episode_timeout_s: 300.0       # wall seconds for one episode (sim stalled -> abort)
