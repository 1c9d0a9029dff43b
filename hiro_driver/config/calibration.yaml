hiro_calibration:
  version: 1
  adc_bits: 12
  joints:
    thumb_mcp_roll:
      offset: 2264.0
      scale: 0.0012783173232380344
      sign: 1
    thumb_mcp_pitch:
      offset: 1697.0
      scale: 0.0012783173232380344
      sign: 1
    thumb_pip:
      offset: 1814.0
      scale: 0.0012783173232380344
      sign: 1
    index_mcp_roll:
      offset: 2416.0
      scale: 0.0012783173232380344
      sign: -1
    index_mcp_pitch:
      offset: 2657.0
      scale: 0.0012783173232380344
      sign: 1
    index_pip:
      offset: 1608.0
      scale: 0.0012783173232380344
      sign: 1
    middle_mcp_roll:
      offset: 1530.0
      scale: 0.0012783173232380344
      sign: 1
    middle_mcp_pitch:
      offset: 1656.0
      scale: 0.0012783173232380344
      sign: -1
    middle_pip:
      offset: 1876.0
      scale: 0.0012783173232380344
      sign: 1
    ring_mcp_roll:
      offset: 1642.0
      scale: 0.0012783173232380344
      sign: 1
    ring_mcp_pitch:
      offset: 2157.0
      scale: 0.0012783173232380344
      sign: 1
    ring_pip:
      offset: 2192.0
      scale: 0.0012783173232380344
      sign: -1
    little_mcp_roll:
      offset: 1563.0
      scale: 0.0012783173232380344
      sign: 1
    little_mcp_pitch:
      offset: 2129.0
      scale: 0.0012783173232380344
      sign: 1
    little_pip:
      offset: 1439.0
      scale: 0.0012783173232380344
      sign: 1
