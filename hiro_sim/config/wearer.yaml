# Parameter defaults of the `wearer` node (hiro_sim.wearer_node.WearerNodeConfig validates them).
# The node runs on simulated time (override with -p use_sim_time:=false).
wearer:
  ros__parameters:
    use_sim_time: true             # the wearer's timing follows the simulator's /clock
    # tasks: the default is hiro_msgs_py.tasks.BC_TASKS (the paper's five, in its order);
    #        override with any of hiro_sim.tasks.TASKS, e.g. -p "tasks:=[cup, faucet]"
    episodes_per_task: 3
    seed: 1                       # episode seeds: seed * 1000 + 100 * task_number + k
    record: true                  # call recorder/start_episode and recorder/stop_episode
    operator_name: virtual_wearer
    command_rate_hz: 50.0         # wearer/joint_targets + rail/command, simulated time
    service_timeout_s: 10.0       # wall seconds for each service (and for the sim to appear)
    episode_timeout_s: 120.0      # wall seconds for one episode (sim stalled -> fail)
    settle_s: 0.3                 # simulated seconds after select_task before the episode
    loop_rate_hz: 200.0           # wall rate of the node's state machine
