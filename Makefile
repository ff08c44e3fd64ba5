# CrossDex on MuJoCo Warp. Every target sets up its own virtual environment first.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TORCH   ?= torch==2.13.0
HAND    ?= all
OBJ     ?= 025_mug
OBJS    ?= all
EPISODES ?=
APPROACH ?= top
POSE    ?= power
JOBS    ?= 2
HANDS   ?= train
ENVS    ?= 8192
ITERS   ?= 1000
GPUS    ?= 1
DEVICE  ?= $(shell $(BIN)/python -c "import torch; print('cuda:0' if torch.cuda.is_available() else 'cpu')" 2>/dev/null || echo cpu)

.PHONY: setup test test-fast demo grasp-check start-states fall-report approach-report assets retarget hand-check teacher teachers distill finetune tables publish eval bench render bundle bundle-commit clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q "$(TORCH)"        # CPU wheel first, so no CUDA build is pulled
	$(BIN)/pip install -q -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(BIN)/pytest -q

test-fast: $(STAMP)
	$(BIN)/pytest -q -m "not slow"

demo: $(STAMP)
	$(BIN)/crossdex demo --hand allegro --object $(OBJ)

grasp-check: $(STAMP)   # can each hand lift OBJ with a scripted grasp? (before training on it; POSE=pinch, SCENE="cone=elliptic")
	$(BIN)/crossdex grasp-check --object $(OBJ) --hands $(HAND) --device $(DEVICE) --approach $(APPROACH) \
		--hand-pose $(POSE) $(if $(SCENE),--scene $(SCENE),)

start-states: $(STAMP)   # capture grasps of OBJ for the start-state curriculum (--env start_state_fraction=...)
	$(BIN)/crossdex start-states --object $(OBJ) --hands $(HAND) --device $(DEVICE) --approach $(APPROACH) \
		--hand-pose $(POSE) $(if $(SCENE),--scene $(SCENE),)

fall-report: $(STAMP)   # where and how a checkpoint's objects fall off the table
	@test -n "$(CKPT)" || (echo "make fall-report needs CKPT=path/to/model_<iter>.pt" && exit 2)
	$(BIN)/crossdex fall-report --ckpt $(CKPT) --device $(DEVICE)

approach-report: $(STAMP)   # how close a checkpoint's hands get to the object from the rest pose, where they hover; FINISH=step: scripted close+lift from there
	@test -n "$(CKPT)" || (echo "make approach-report needs CKPT=path/to/model_<iter>.pt" && exit 2)
	$(BIN)/crossdex approach-report --ckpt $(CKPT) --device $(DEVICE) $(if $(FINISH),--script-finish $(FINISH))

assets: $(STAMP)
	$(BIN)/crossdex objects --objects $(OBJS) --jobs $(JOBS)

retarget: $(STAMP)
	$(BIN)/crossdex retarget --hand $(HAND)

hand-check: $(STAMP)   # URDF sanity report of HAND (masses, inertias, centres of mass, joint limits, mimics)
	$(BIN)/crossdex hand-check $(HAND)

# GPUS=N > 1: one process per GPU through torchrun (docs/multi-gpu.md); NVLink multicast stays off.
TEACHER = $(if $(filter-out 1,$(GPUS)),NCCL_NVLS_ENABLE=0 $(BIN)/python -m torch.distributed.run --standalone \
	--nproc_per_node=$(GPUS) -m crossdex.cli teacher,$(BIN)/crossdex teacher)

# EPISODES=N: episodes per hand of the final evaluation (default 512 on CUDA, fewer on the CPU: crossdex.rl.evaluate)
EVAL_EPISODES = $(if $(EPISODES),--eval-episodes $(EPISODES),)
# ARGS="...": more options of the command a target runs (teacher, teachers, distill, finetune, eval), e.g.
# ARGS="--eval-hands train --eval-starts own --seed 1"

teacher: $(STAMP)
	$(TEACHER) --object $(OBJ) --hands $(HANDS) --envs $(ENVS) --iters $(ITERS) \
		--device $(DEVICE) $(if $(RESUME),--resume,) $(if $(RECIPE),--recipe $(RECIPE),) $(EVAL_EPISODES) $(ARGS)

teachers: $(STAMP)   # one teacher per object side by side on one device (default the five ablation objects)
	$(BIN)/crossdex teachers --objects $(if $(filter command line,$(origin OBJS)),$(OBJS),ycb5) \
		--hands $(HANDS) --envs $(ENVS) --iters $(ITERS) --device $(DEVICE) $(if $(RECIPE),--recipe $(RECIPE),) \
		$(if $(MINUTES),--time-limit $(MINUTES),) $(if $(STREAMS),--scene stream_per_model=true,) $(ARGS)

distill: $(STAMP)   # one student over OBJS (default the five ablation objects)
	$(BIN)/crossdex distill --objects $(if $(filter command line,$(origin OBJS)),$(OBJS),ycb5) \
		--hands $(HANDS) --envs $(ENVS) --iters $(ITERS) --device $(DEVICE) $(if $(RESUME),--resume,) $(EVAL_EPISODES) \
		$(ARGS)

finetune: $(STAMP)
	$(BIN)/crossdex finetune --hand $(if $(filter command line,$(origin HAND)),$(HAND),leap) \
		$(if $(FROM),--from $(FROM),) $(if $(filter command line,$(origin OBJ)),--object $(OBJ),) \
		$(if $(METHOD),--method $(METHOD),) $(if $(BETA),--kl-coef $(BETA),) \
		$(if $(filter command line,$(origin ITERS)),--iters $(ITERS),) \
		--envs $(ENVS) --device $(DEVICE) $(if $(RESUME),--resume,) $(EVAL_EPISODES) $(ARGS)

tables: $(STAMP)   # published + local results -> runs/results.md; PUBLISH=1: docs/results alone -> docs/results.md
	$(BIN)/crossdex tables $(if $(PUBLISH),--publish,)

publish: $(STAMP)   # copy local result JSONs and images (FILES="runs/results/x.json runs/img/demo.png") into docs/
	@test -n "$(FILES)" || (echo "make publish needs FILES=\"runs/results/<file>.json runs/img/<image>.png ...\"" && exit 2)
	$(BIN)/crossdex publish $(FILES)

eval: $(STAMP)
	@test -n "$(CKPT)" || (echo "make eval needs CKPT=path/to/model_<iter>.pt" && exit 2)
	$(BIN)/crossdex eval --ckpt $(CKPT) --device $(DEVICE) \
		--hands $(if $(filter command line,$(origin HANDS)),$(HANDS),all) \
		$(if $(filter command line,$(origin OBJ)),--object $(OBJ),) $(if $(EPISODES),--episodes $(EPISODES),) $(ARGS)

bench: $(STAMP)   # the headline: worlds in captured grasps of the mug (make start-states OBJ=025_mug first), step breakdown
	$(BIN)/crossdex bench --device $(DEVICE) --object 025_mug --scenario grasp --breakdown \
		$(if $(filter cpu,$(DEVICE)),--envs 16 --steps 20,--envs 8192,16384)
	$(BIN)/crossdex bench --device $(DEVICE) $(if $(filter cpu,$(DEVICE)),--envs 16 --steps 20,)
	$(BIN)/python tools/bench_retarget.py
	$(BIN)/python tools/bench_student.py --device $(DEVICE) $(if $(filter cpu,$(DEVICE)),--batch 64 --steps 2,)

render: $(STAMP)   # each hand (HAND=name[,name]; default all) on the arm: runs/img/hands/<hand>.png and a montage
	MUJOCO_GL=egl $(BIN)/crossdex render --hands $(HAND)

bundle:   # everything a run on a GPU node without internet needs (wheels, assets, objects, nets, start states) in parts: docs/offline.md
	bash tools/offline/bundle.sh

bundle-commit:   # record the tree's commit in the bundle before sending the tree to the node: docs/offline.md
	bash tools/offline/bundle.sh commit

clean:
	rm -rf .cache .pytest_cache
