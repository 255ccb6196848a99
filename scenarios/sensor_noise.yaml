description: "flat_turn with a robot's sensors and motors: IMU noise, 14-bit encoders, 1 ms bus delay, motor speed line"
base: flat_turn.yaml
# Sensor models on the controller's inputs (issue 17); seeded by `seed`. Every figure's source is in its note.
sensors:
  - {connection: ctrl.rpy, kind: noise, value: 0.0044,
     note: "0.25 deg: roll/pitch accuracy of a MEMS AHRS (MicroStrain 3DM-GX5-25 datasheet, +-0.25 deg static)"}
  - {connection: ctrl.rpy_rate, kind: noise, value: 0.0020,
     note: "gyro noise density 0.005 deg/s/sqrt(Hz) (3DM-GX5-25 datasheet) over the 500 Hz band of 1 kHz samples"}
  - {connection: ctrl.q, kind: quantization, value: 0.0003835,
     note: "14-bit absolute magnetic encoder, 2 pi / 16384 rad (ams AS5047P datasheet), read at the joint"}
  - {connection: ctrl.dq, kind: noise, value: 0.02,
     note: "the encoder quantum differentiated at 1 ms (0.38 rad/s) and averaged over 20 ms; an estimate"}
  - {connection: ctrl.f_n, kind: noise, value: 1.0,
     note: "foot force sensor, 0.5 % of a 200 N range; an estimate for a strain-gauge foot (not a datasheet)"}
  - {connection: ctrl.pos, kind: noise, value: 0.001,
     note: "1 mm: an external position fix (motion capture quotes 0.2-0.3 mm); leg odometry would drift more"}
  - {connection: ctrl.rpy, kind: delay, value: 1, note: "one 1 ms bus cycle (1 kHz EtherCAT/SPI, as the loop rate)"}
  - {connection: ctrl.rpy_rate, kind: delay, value: 1, note: "one 1 ms bus cycle"}
  - {connection: ctrl.q, kind: delay, value: 1, note: "one 1 ms bus cycle"}
  - {connection: ctrl.dq, kind: delay, value: 1, note: "one 1 ms bus cycle"}
  - {connection: ctrl.f_n, kind: delay, value: 1, note: "one 1 ms bus cycle"}
robot:
  # Unitree A1 joint motor (datasheet): 33.5 N.m peak, 21 rad/s at the output; the URDF's 30/40 N.m limits stay.
  # The current loop's bandwidth (about 1 kHz) as a 0.5 ms first-order lag: an estimate.
  actuator: {no_load_speed: 21.0, lag: 0.0005}
