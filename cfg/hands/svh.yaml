# SCHUNK SVH (right), 20 joints driven by 9 motors through mimic couplings.
name: svh
split: train
urdf: robots/urdf/rm65_svh_right.urdf
hand_urdf: robots/hands/svh_right.urdf
mount_joint: arm_hand_joint
hand_root_link: right_hand_base_link
palm_link: right_hand_e1
palm_offset: [0.0, 0.007, 0.054]
fingertip_links: [thtip, fftip, mftip, rftip, lftip]
actuated_joints: [right_hand_Thumb_Flexion, right_hand_Thumb_Opposition, right_hand_Index_Finger_Distal,
                  right_hand_Index_Finger_Proximal, right_hand_Middle_Finger_Proximal,
                  right_hand_Middle_Finger_Distal, right_hand_Ring_Finger, right_hand_Pinky,
                  right_hand_Finger_Spread]
# joint = multiplier * driver + offset (from the <mimic> tags, commented out in the assembled URDF)
coupled_joints:
  - {joint: right_hand_j5, driver: right_hand_Thumb_Opposition, multiplier: 1.0, offset: 0.0}
  - {joint: right_hand_j3, driver: right_hand_Thumb_Flexion, multiplier: 1.01511, offset: 0.0}
  - {joint: right_hand_j4, driver: right_hand_Thumb_Flexion, multiplier: 1.44889, offset: 0.0}
  - {joint: right_hand_j14, driver: right_hand_Index_Finger_Distal, multiplier: 1.0450, offset: 0.0}
  - {joint: right_hand_j15, driver: right_hand_Middle_Finger_Distal, multiplier: 1.0454, offset: 0.0}
  - {joint: right_hand_j12, driver: right_hand_Ring_Finger, multiplier: 1.3588, offset: 0.0}
  - {joint: right_hand_j16, driver: right_hand_Ring_Finger, multiplier: 1.42093, offset: 0.0}
  - {joint: right_hand_j13, driver: right_hand_Pinky, multiplier: 1.35880, offset: 0.0}
  - {joint: right_hand_j17, driver: right_hand_Pinky, multiplier: 1.42307, offset: 0.0}
  - {joint: right_hand_index_spread, driver: right_hand_Finger_Spread, multiplier: 0.5, offset: 0.0}
  - {joint: right_hand_ring_spread, driver: right_hand_Finger_Spread, multiplier: 0.5, offset: 0.0}
retarget:   # measured by crossdex.retarget.frames.measure_alignment (docs/retargeting.md)
  scale: 1.15          # human keypoints are multiplied by this: mean robot/human palm-centre->tip length (was 1.0)
  finger_axis: [0.0, -0.046, 0.999]   # palm-link-frame direction palm centre -> middle tip (rest pose)
  palm_normal: [0.265, 0.963, 0.044]   # palm-link-frame direction out of the palm (fingers flex to this side)
# the scripted power grasp's palm sits 4 cm further back than the other hands' (its long palm; the mug: set-backs
# 0.08-0.09 m succeed, 0.02-0.07 and 0.10 m do not; docs/training.md, 2026-12-22)
grasp_set_back: 0.04
