rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 50431089924
  starting_time:
    nanoseconds_since_epoch: 1797512175039970570
  message_count: 91627
  topics_with_message_count:
  - topic_metadata:
      name: /actuator/command
      type: bifmorph_msgs/msg/ActuatorCommand
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_0a93ca46e221b8dada976ebfe4fc0cc0a296ca1bbae90ca6826822cc645bc130
    message_count: 42063
  - topic_metadata:
      name: /boundary/points
      type: bifmorph_msgs/msg/BoundaryPoint
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_f2d2235b7353ebcc0223408103a0b0e840adbf9197501d8cee0ae281cab5f048
    message_count: 1
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 4207
  - topic_metadata:
      name: /controller/gains
      type: bifmorph_msgs/msg/FeedbackGains
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_7552e1d013172b1f7ef592a5d1bd0f08eea9fc3ff102a2c7afd065fd834bc89d
    message_count: 9
  - topic_metadata:
      name: /controller/lease
      type: bifmorph_msgs/msg/LoopLease
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_53f61d54b7b4a0357dc457a4639f562918379c65348be29d9e59109dcf7c8c59
    message_count: 1391
  - topic_metadata:
      name: /detector/estimate
      type: bifmorph_msgs/msg/DamageEstimate
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_ab4ae61e235d9f29190b79b8204da62ee769799fbc5dae7a789118583792bdd2
    message_count: 1
  - topic_metadata:
      name: /plant/status
      type: bifmorph_msgs/msg/PlantStatus
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d05e674a781fca54dd55f4c4398f39bd74805a381652df64661bb4b51c639a67
    message_count: 841
  - topic_metadata:
      name: /plant/trace
      type: bifmorph_msgs/msg/SensorTrace
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_269371cf1af23e09b7369e0839f16ad6b1caa98aeecb29eb2ad9adbe46d6e4c1
    message_count: 210
  - topic_metadata:
      name: /scheduler/status
      type: bifmorph_msgs/msg/SchedulerStatus
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_00e879e06e0fa1edcd954a34e601aed431b6482f567ee0bf2f2379c54d5e9dda
    message_count: 841
  - topic_metadata:
      name: /sensor/sample
      type: bifmorph_msgs/msg/SensorSample
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_2c98236b286f6499e6b31ee6c4ce9403b74d5acf16dfe1d46a6e18b7e36b5981
    message_count: 42063
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - mid10_sweep_0.mcap
  files:
  - path: mid10_sweep_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797512175039970570
    duration:
      nanoseconds: 50431089924
    message_count: 91627
  custom_data:
    mcap_chunk_compression: zstd
  ros_distro: jazzy
