# Parameters of viz_node (node `viz`): the run live in Foxglove (foxglove-sdk WebSocket server).
#   viz_node --ros-args --params-file config/params/viz_node.yaml [-p name:=value ...]
/**:
  ros__parameters:
    scenario: pipe               # must be the simulator's scenario (the robot model places the links)
    scenario_file: ""
    clearance: -1.0             # m: as the other nodes (not used for drawing)
    host: 127.0.0.1              # the WebSocket binds here: this machine only (0.0.0.0: every interface)
    port: 8765                   # ws://host:port in Foxglove (0: any free port, logged)
    rate: 20.0                   # Hz of wall clock: frame transforms and the executed tip path (>= 10)
    executed_path_points: 3000   # the executed tip path keeps this many points (cleared by a new plan)
    record: ""                   # a new directory: a rosbag2 MCAP bag of every topic the node reads ('': none)
    executor: events             # events | single_threaded | multi_threaded
