# Defaults of `ros2 run hiro_bc policy` (hiro_bc.policy_node.PolicyNodeConfig validates them).
policy:
  ros__parameters:
    checkpoint: ""             # path of a checkpoint written by `train` (required)
    threshold: 0.5             # binary mode: a joint steps when its probability is >= threshold, in (0, 1)
    num_threads: 1             # torch intra-op threads for inference (1 leaves a core free)
    device: "cpu"              # "cpu" or "cuda"
    action_mode: ""            # "binary" or "ternary": refuse a checkpoint of the other mode; "": either
    stale_timeout_s: 0.5       # no image (or an image stamped older) for this long: stop publishing
    diagnostics_period_s: 1.0  # period of the /diagnostics status, seconds
