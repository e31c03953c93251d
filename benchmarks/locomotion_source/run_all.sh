#!/usr/bin/env bash
# Issue #12, step 2: settings under which adversarial imitation imitates in the locomotion SOURCES
# (no dynamics shift). Candidates are tried on tuning seeds 100-101 only, through --set overrides;
# the winner goes into zoo_configs (generator.yml / airl.yml), and only then run the report seeds:
#   bash benchmarks/locomotion_source/run_all.sh tune HalfCheetah [candidate]   # one worker per pair and core
#   bash benchmarks/locomotion_source/run_all.sh tune Ant
#   bash benchmarks/locomotion_source/run_all.sh report HalfCheetah # seeds 0-2 with the zoo_configs settings
#   (SEEDS=0 STAGES=AIRL ... report HalfCheetah: one worker's share)
# Resumable: finished runs are skipped, a killed run continues from its last evaluation point.
# Scores: python -m sb3_odirl.benchmark.table benchmarks/tuning/locomotion_source/* (random 0, expert 1).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python
PAIR=${2:?HalfCheetah or Ant}
ENV=Odirl${PAIR}-source-v0
N_GIVEN=${N:-}
N=${N:-3000000}   # tuning budget per run (the issue allows up to 5M); report: the YAML's unless N is given
compare() { "$PY" -m sb3_odirl.benchmark.compare --env "$ENV" --evals 10 --episodes 5 "$@"; }
CAND=${3:-imitation_tuned}
# Candidate "imitation_tuned": imitation's tuned_hps for seals HalfCheetah / Ant (README, design
# notes: figures, not code), with the normalization its recipes use (normalize_reward_output,
# normalize_policy_features; the reward net's input RunningNorm is on by default).
# Candidate "zoo_ppo": rl-baselines3-zoo's tuned PPO for HalfCheetah-v3 (its hyperparams/ppo.yml:
# log_std_init -2, 256x256 ReLU, 1 env x 512 steps, 20 epochs, lr 2.06e-5, gamma 0.98), whose
# small initial std keeps -log pi from swamping f in AIRL's logit (issue #12); its VecNormalize is
# replaced by the same normalization options; 16 discriminator updates of 512 + 512 per round.
# Candidate "zoo_ppo_8envs": zoo_ppo with its 512 samples per round from 8 envs x 64 steps (speed).
# Candidate "zoo_ppo_64": zoo_ppo_8envs with 64x64 nets (the PPO update's cost).
# Candidate "zoo_ppo_64_fixed" (Ant): zoo_ppo_64 with log_std_init -1, trained with a fixed horizon.
# Candidate "zoo_ppo_64_disc4" (and Ant "zoo_ppo_64_fixed_disc4"): the same generator with 4
# discriminator updates per round instead of 16, i.e. each generator sample is seen 4 times as in
# imitation's tuned AIRL recipes (16 x 2048 over 8192 per round); with 16 the discriminator reached
# accuracy 1.00 on both classes (loss 4e-8) from 600k steps on (issue #12).
# Candidate "zoo_ppo_64_logstd-1": zoo_ppo_64 with log_std_init -1: at -2 (std 0.135, narrowing to
# 0.09 by 700k) the generator finds the expert's actions so improbable (log pi of them -150 to -290
# nats) that AIRL's logit f - log pi calls them expert without f, so f learns from the generator's
# samples alone (issue #12; disc_stats' neg_log_pi_expert).
# Candidate "zoo_ppo_64_logstd-1_ent": zoo_ppo_64_logstd-1 with ent_coef 0.01 (DYNAIL's HalfCheetah PPO,
# also on imitation): with 4e-4 the generator narrowed (own -log pi 2.5 -> 0.7 nats) and the expert's
# actions grew improbable under it (-log pi 19 -> 162 nats over 1M), AIRL flat at 0.40-0.47 from 500k.
# Candidate "zoo_ppo_64_logstd-1_demos200": zoo_ppo_64_logstd-1 with 200 demonstration episodes (the bundle's 25
# topped up with the bundled expert's own, cached): with 25 (25k transitions) each expert sample is drawn
# about 640 times over 1M steps and the discriminator separates both classes perfectly (accuracy 1.00, loss
# 0.00 to 0.01); the paper's code learned from 1,000 episodes.
# Candidate "zoo_ppo_64_logstd-1_logit": zoo_ppo_64_logstd-1 with the generator maximizing the discriminator's
# logit log D - log(1 - D) (policy_reward=logit). GAIL: instead of imitation's softplus(logit), which saturates
# to 0 on 3/4 of the generator's samples (see _disc4). AIRL: the AIRL paper's f - log pi (so no output
# normalization) instead of imitation's f:
# with f the discriminator's loss was 0.00 from 100k on and its logit separated the classes through -log pi
# alone (expert's actions 19 -> 162 nats as the generator narrowed, the generator's own 2.5 -> 0.7), so f had
# no gradient left; f - log pi is max-entropy RL on f (entropy weight 1), which keeps the generator broad.
# Candidate "zoo_ppo_64_logstd-1_logit_retnorm": zoo_ppo_64_logstd-1_logit with the generator's reward divided by the
# running std of its discounted return (normalize_policy_reward; PPO on the true reward: SB3's VecNormalize of the
# reward), the half of rl-zoo's `normalize: true` the candidates above dropped: at the end of the _logit run the
# generator's rewards were -8 per step (returns -410), so PPO's value loss had 570x the policy loss's gradient norm
# and the clip to max_grad_norm 0.8 left the policy's per-parameter gradients at Adam's eps (55% below 1e-5).
# Candidate "zoo_ppo_ant_terminating" (Ant): zoo_ppo_ant trained with Ant's own termination (the paper's setting)
# instead of the fixed horizon, under which the policies hop above healthy_z_range and the terminating evaluation
# ends their episodes early.
# Candidate "zoo_ppo_ant_terminating_softplus_retnorm" (Ant): zoo_ppo_ant_terminating with the paper's code's generator
# reward softplus(f - log pi) = -log(1 - D) (policy_reward=softplus), which is positive, so that staying alive pays
# where imitation's output-normalized f paid for ending the episode (zoo_ppo_ant_terminating: 60-100% of the
# evaluation episodes terminated), with the return normalization (_retnorm) that scales without moving its sign.
# Candidate "zoo_ppo_ant_absorbing" (Ant): zoo_ppo_ant with the health check's termination made an absorbing state
# (env_kwargs absorbing_termination: DAC's absorbing state, the zero observation, reward 0 until the time limit):
# the fixed horizon AIRL-style rewards need, and a learned reward that can price the hops that end the terminating
# evaluation's episodes.
# Candidate "sac": a SAC generator with rl-zoo's SAC settings for HalfCheetah (its hyperparams/sac.yml:
# SB3's defaults, 256x256, batch 256, lr 3e-4, gamma 0.99, learning_starts 10000; our bundled experts
# are SAC too), one env; a round is 1,000 steps, then 16 discriminator updates of 512 + 512; the
# replayed rewards are relabelled by the current learned reward. Why: the generator's own sample
# efficiency bounds AIRL's; PPO with zoo_ppo_64 on the TRUE source reward is at 0.43 at 300k and
# dips to 0.28 at 600k before 0.60 at 800k, while SAC (the experts' algorithm) learns HalfCheetah
# in far fewer steps.
# Candidate "sac_64": "sac" with 64x64 nets and fused Adam (optimizer_kwargs fused=True; SAC's own
# Adam has no eps override): SAC's cost is its one gradient step per env step, 57 ms per step with
# 256x256 on this machine against 26 ms with 64x64 fused (HalfCheetah, beside two runs), while AIRL
# with the 256x256 SAC generator was the best AIRL of the screen at 100k (2,141).
# Candidate "zoo_ppo_bc": zoo_ppo with the generator cloned from the demonstrations first (1M
# demonstration samples, 40 passes), the lever that made AIRL imitate on the paper's maze.
case "$PAIR:$CAND" in
  HalfCheetah:imitation_tuned)
    GEN=(n_envs=8 n_steps=1024 batch_size=64 n_epochs=5 learning_rate=4.7e-4 gamma=0.95 gae_lambda=0.95
         clip_range=0.1 ent_coef=5.5e-4 vf_coef=0.11 max_grad_norm=0.8 "policy_kwargs={net_arch: [32, 32]}")
    DISC=(demo_batch_size=2048 gen_replay_buffer_capacity=512 n_disc_updates_per_round=16)
    ;;
  HalfCheetah:zoo_ppo)
    GEN=(n_envs=1 n_steps=512 batch_size=64 n_epochs=20 learning_rate=2.0633e-5 gamma=0.98 gae_lambda=0.92
         clip_range=0.1 ent_coef=0.000401762 vf_coef=0.58096 max_grad_norm=0.8
         "policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[256, 256], vf=[256, 256]))")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  HalfCheetah:zoo_ppo_8envs)   # zoo_ppo's update on the same 512 samples per round, from 8 envs x 64 steps:
    # torch's per-call cost of the policy and the learned reward is paid once per 8 env steps (5x less
    # wall time per step on this machine); gamma * lambda = 0.9, so GAE cut at 64 steps loses 0.9^64 < 0.001.
    GEN=(n_envs=8 n_steps=64 batch_size=64 n_epochs=20 learning_rate=2.0633e-5 gamma=0.98 gae_lambda=0.92
         clip_range=0.1 ent_coef=0.000401762 vf_coef=0.58096 max_grad_norm=0.8
         "policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[256, 256], vf=[256, 256]))")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  HalfCheetah:zoo_ppo_64|HalfCheetah:zoo_ppo_64_disc4)   # zoo_ppo_8envs with 64x64 policy and value nets: 20 epochs of 256x256 made the
    # PPO update 87% of PPO's time here (6.8 ms per target step, 1M steps in about 2 h per core)
    GEN=(n_envs=8 n_steps=64 batch_size=64 n_epochs=20 learning_rate=2.0633e-5 gamma=0.98 gae_lambda=0.92
         clip_range=0.1 ent_coef=0.000401762 vf_coef=0.58096 max_grad_norm=0.8
         "policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[64, 64], vf=[64, 64]))")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  HalfCheetah:zoo_ppo_64_logstd-1|HalfCheetah:zoo_ppo_64_logstd-1_disc4|HalfCheetah:zoo_ppo_64_logstd-1_ent|HalfCheetah:zoo_ppo_64_logstd-1_demos200|HalfCheetah:zoo_ppo_64_logstd-1_logit|HalfCheetah:zoo_ppo_64_logstd-1_demos200_logit|HalfCheetah:zoo_ppo_64_logstd-1_logit_retnorm)
    # _disc4 for GAIL: with 16 updates its discriminator saturates (logit -30..-13 on 3/4 of the
    # generator's samples at 400k) and softplus(logit) ~ 0; _ent: ent_coef 0.01 instead of rl-zoo's
    ent=0.000401762; [ "$CAND" = zoo_ppo_64_logstd-1_ent ] && ent=0.01
    GEN=(n_envs=8 n_steps=64 batch_size=64 n_epochs=20 learning_rate=2.0633e-5 gamma=0.98 gae_lambda=0.92
         clip_range=0.1 ent_coef=$ent vf_coef=0.58096 max_grad_norm=0.8
         "policy_kwargs=dict(log_std_init=-1, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[64, 64], vf=[64, 64]))")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  HalfCheetah:sac|Ant:sac|HalfCheetah:sac_64|Ant:sac_64)
    nets="dict(net_arch=[256, 256])"
    [ "$CAND" = sac_64 ] && nets="dict(net_arch=[64, 64], optimizer_kwargs=dict(fused=True))"
    GEN=(generator_class=SAC n_envs=1 n_steps=null n_epochs=null gae_lambda=null ent_coef=null batch_size=256
         learning_rate=3.0e-4 gamma=0.99 "policy_kwargs=$nets" gen_train_timesteps=1000
         "generator_kwargs={learning_starts: 10000}")
    [ "$PAIR" = Ant ] && GEN+=("env_kwargs={terminate_when_unhealthy: false}")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  HalfCheetah:zoo_ppo_bc)   # the same, the generator starting from behaviour cloning (as on the paper's maze)
    GEN=(n_envs=1 n_steps=512 batch_size=64 n_epochs=20 learning_rate=2.0633e-5 gamma=0.98 gae_lambda=0.92
         clip_range=0.1 ent_coef=0.000401762 vf_coef=0.58096 max_grad_norm=0.8
         "policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[256, 256], vf=[256, 256]))")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16 bc_pretrain_samples=1000000)
    ;;
  Ant:zoo_ppo_64_fixed|Ant:zoo_ppo_64_fixed_disc4)   # HalfCheetah's zoo_ppo_64 with rl-zoo's Ant initial std (AntBulletEnv: log_std_init -1),
    # trained with a fixed horizon (env_kwargs; imitation's seals/Ant has one, AIRL-style rewards need it);
    # every evaluation runs the registered, terminating Ant.
    GEN=(n_envs=8 n_steps=64 batch_size=64 n_epochs=20 learning_rate=2.0633e-5 gamma=0.98 gae_lambda=0.92
         clip_range=0.1 ent_coef=0.000401762 vf_coef=0.58096 max_grad_norm=0.8
         "policy_kwargs=dict(log_std_init=-1, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
         "env_kwargs={terminate_when_unhealthy: false}")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  Ant:zoo_ppo_ant|Ant:zoo_ppo_ant_logit|Ant:zoo_ppo_ant_terminating|Ant:zoo_ppo_ant_terminating_softplus_retnorm|Ant:zoo_ppo_ant_absorbing)
    # rl-zoo's own Ant-v3 PPO (its hyperparams/ppo.yml: SB3's PPO defaults, normalized, 1M steps;
    # 64x64 tanh, lr 3e-4, 2048 samples per round, 10 epochs of 64, gamma 0.99, lambda 0.95) with its 2048
    # samples from 8 envs x 256 steps, log_std_init -1 (its AntBulletEnv's) and a fixed horizon as zoo_ppo_64_fixed,
    # whose HalfCheetah learning rate (2e-5) left PPO on the true reward standing still to 300k.
    # _terminating: trained in the registered Ant, which terminates when the torso leaves healthy_z_range, as the
    # paper's code trained (gym's Ant): with the fixed horizon the Ant policies learn to hop above z = 1.0 and the
    # terminating evaluation ends those episodes early (docs/results-locomotion.md). _absorbing: the health check's
    # termination made an absorbing state instead of no termination at all.
    case "$CAND" in
      *_terminating*) ENV_KWARGS="env_kwargs={terminate_when_unhealthy: true}" ;;
      *_absorbing) ENV_KWARGS="env_kwargs={absorbing_termination: true}" ;;
      *) ENV_KWARGS="env_kwargs={terminate_when_unhealthy: false}" ;;
    esac
    GEN=(n_envs=8 n_steps=256 batch_size=64 n_epochs=10 learning_rate=3.0e-4 gamma=0.99 gae_lambda=0.95
         clip_range=0.2 ent_coef=0.0 vf_coef=0.5 max_grad_norm=0.5 "policy_kwargs=dict(log_std_init=-1)"
         "$ENV_KWARGS")
    DISC=(demo_batch_size=512 n_disc_updates_per_round=16)
    ;;
  Ant:imitation_tuned)
    GEN=(n_envs=8 n_steps=1024 batch_size=16 n_epochs=10 learning_rate=3.2e-5 gamma=0.995 gae_lambda=0.8
         clip_range=0.3 "policy_kwargs={net_arch: [64, 64]}")
    DISC=(demo_batch_size=8192 gen_replay_buffer_capacity=8192 n_disc_updates_per_round=16)
    ;;
  *) echo "unknown pair or candidate $PAIR $CAND" >&2; exit 2 ;;
esac
case "$CAND" in *_disc4) DISC=(demo_batch_size=512 n_disc_updates_per_round=4) ;; esac
case "$CAND" in *_retnorm) GEN+=(normalize_policy_reward=true) ;; esac
case "$CAND" in *_demos200|*_demos200_*) DISC+=(demonstration_episodes=200) ;; esac
FEATURES=normalize_policy_features=true
case "$CAND" in sac|sac_64) FEATURES=normalize_policy_features=false ;; esac  # as rl-zoo's SAC
NORM=(normalize_reward_output=true "$FEATURES")
# _logit: the generator maximizes the discriminator's logit log D - log(1 - D) (policy_reward=logit): AIRL's
# f - log pi, whose -log pi cannot be output-normalized with f; GAIL's unsaturated logit, which can
case "$CAND" in *_logit|*_logit_*) DISC+=(policy_reward=logit) ;; esac
case "$CAND" in *_softplus|*_softplus_*) DISC+=(policy_reward=softplus) ;; esac  # GAIL's default already
STAGES=${STAGES:-"AIRL GAIL PPO"}   # which of the tuning runs to make, e.g. STAGES=PPO for the ceiling only
case "${1:?tune or report}" in
  tune)
    out=benchmarks/tuning/locomotion_source/${PAIR}_${CAND}
    [ "$N" = 3000000 ] || out=${out}_$N
    for stage in $STAGES; do
      case $stage in
        AIRL|GAIL) norm=("${NORM[@]}")
          [[ $stage = AIRL && ( $CAND = *_logit || $CAND = *_logit_* || $CAND = *_softplus_* ) ]] &&
            norm=(normalize_reward_output=false "$FEATURES")
          compare --seeds "${SEEDS:-100,101}" -n "$N" --methods "$stage" --out "$out" \
            --set "${GEN[@]}" "${DISC[@]}" "${norm[@]}" ;;
        PPO) compare --seeds "${SEEDS:-100,101}" -n "$N" --methods "PPO (ground truth)" --out "$out" \
               --set "${GEN[@]}" "$FEATURES" ;;  # the generator alone (SAC for "sac") on the true reward
        *) echo "unknown stage $stage (AIRL, GAIL or PPO)" >&2; exit 2 ;;
      esac
    done
    ;;
  report)   # the zoo_configs settings (no --set); SEEDS and STAGES split the runs between workers
    methods=()
    for stage in $STAGES; do
      case $stage in AIRL|GAIL) methods+=("$stage") ;; PPO) methods+=("PPO (ground truth)") ;;
        *) echo "unknown stage $stage (AIRL, GAIL or PPO)" >&2; exit 2 ;; esac
    done
    budget=(); [ -z "$N_GIVEN" ] || budget=(-n "$N")
    compare --seeds "${SEEDS:-0,1,2}" "${budget[@]}" --methods "${methods[@]}" --out "benchmarks/locomotion_source/${PAIR}"
    ;;
esac
