# Success rates reported in the CrossDex paper (Yuan et al., "Cross-Embodiment Dexterous Grasping with Reinforcement
# Learning", ICLR 2025, arXiv:2410.02479), as quoted in this project's issue 7 (not re-measured). `make tables`
# (crossdex.reports.tables) prints them beside ours. train = mean over the four training hands (Shadow, Allegro, SVH,
# Ability); unseen = mean over LEAP and Inspire, zero-shot.
main:
  state:   {objects: YCB-5, train: 0.892, unseen: 0.482}   # state teachers, CrossDex = the DexPilot row below
  student: {objects: YCB-45, train: 0.800, unseen: 0.352}  # vision-based student, 45 objects
retarget_ablation:                                          # state teachers, YCB-5
  position: {objects: YCB-5, train: 0.884, unseen: 0.500}
  vector:   {objects: YCB-5, train: 0.841, unseen: 0.435}
  dexpilot: {objects: YCB-5, train: 0.892, unseen: 0.482}
finetune:                                                   # state, 5 objects: success on the hand after finetuning
  leap:
    crossdex: 0.872
    no_pretrain: 0.758
    mt_raw_a: 0.798
