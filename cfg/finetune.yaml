# Finetuning a pretrained cross-embodiment policy on one (unseen) hand (crossdex finetune, docs/finetune.md).
# PPO settings are cfg/ppo.yaml's; the algorithm is crossdex.rl.kl_ppo:KLRegularizedPPO.
#
# kl_coef: beta in  loss = PPO loss + beta * KL(pi || pi0),  pi0 = the frozen pretrained actor.
# Our choice: the paper text we could read gives no value. For a mean shift d in one action dimension at the
# initial std 0.8, KL = d^2 / 1.28, so beta = 0.1 costs 0.0008 at d = 0.1 (negligible next to a surrogate built
# from unit-std advantages) and 0.08 at d = 1 (comparable): small drifts are free, large departures are not.
kl_coef: 0.1
iterations: 500          # PPO iterations of finetuning (our choice; the paper shows curves, not a fixed budget)
load_critic: true        # start the critic from the pretrained one too (false: a fresh critic)
