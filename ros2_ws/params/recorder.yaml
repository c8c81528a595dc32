# Parameters of the recorder node (ros2 run analyzer_node recorder --ros-args --params-file ...).
recorder:
  ros__parameters:
    output: ""                     # (R) bag directory to create; must not exist (set on the command line)
    topics: ["/quad/state", "/quad/cmd_raw", "/quad/cmd", "/quad/suppressor/status", "/quad/episode", "/clock"]
    metadata_json: "{}"            # (R) run configuration stored in the bag metadata
    stop_on_run_end: true          # stop once the run's last episode has ended
    drain_seconds: 0.5             # on stop, take queued messages until quiet this long
    queue_depth: 1000              # (R) KEEP_LAST depth per topic
    metadata_version: 0            # (R) 0: what the active distro's rosbag2 writes; 5 (Humble) or 9 (Jazzy, Kilted)
