# The mrihand pipeline of one subject folder as Make rules (the folder layout: DESIGN.md).
#
#   make -f scripts/pipeline.mk SUBJECT=DIR [BIN=DIR] [ANIM='NAME|FILE.csv ...'] [CHUNK=N] [-j N] [TARGET...]
#
# Targets: seg bones reg rig tet sim pictures all (the default), check; per pose seg-pNN and
# bones-pNN. The poses are the scans SUBJECT/mri/pNN.nii.gz. ANIM names animations
# (SUBJECT/anim/NAME.csv, or CSV files anywhere) for sim: hsim and hskin write sim/NAME/ and
# skinning/NAME/. CHUNK=N runs hsim in chunks of N frames (hsim --frames A:B --checkpoint into
# SUBJECT/sim-chunks/NAME/A-B/, in parallel under -j), collected into sim/NAME/ at the end;
# scripts/slurm/submit.sh runs the same rules as Slurm jobs. Options for the tools: FLAGS (every
# tool, e.g. --quiet) and HSEG_FLAGS, HSEG_FULL_FLAGS, HSURF_FLAGS, HREG_FLAGS, HRIG_FLAGS,
# HTET_FLAGS, HSIM_FLAGS, HSKIN_FLAGS, HVIEW_FLAGS.
#
# Every step is a rule on the files its tool writes, so a second run does nothing and new seeds
# of one pose re-run that pose's segmentation and what depends on it, not the other poses. A
# tool that writes a whole folder is tracked by its --summary JSON in SUBJECT/summary/, which
# the tools write only on success or exit 3 (not converged), and .DELETE_ON_ERROR removes it
# then: a failed step leaves no target behind and runs again next time.

.DELETE_ON_ERROR:
.SUFFIXES:
MAKEFLAGS += --no-builtin-rules
.DEFAULT_GOAL := all

here := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
BIN ?= $(here)/../build/bin
PYTHON ?= python3
FLAGS ?=
HSEG_FLAGS ?=
HSEG_FULL_FLAGS ?=
HSURF_FLAGS ?=
HREG_FLAGS ?=
HRIG_FLAGS ?=
HTET_FLAGS ?=
HSIM_FLAGS ?=
HSKIN_FLAGS ?=
HVIEW_FLAGS ?=

# ---- The subject and its poses (bad input: a message and exit 2, as every tool) ----------

fail = $(error pipeline.mk: $(1))
ifeq ($(strip $(SUBJECT)),)
  $(call fail,give SUBJECT=DIR: the subject folder (README.md: Make and Slurm))
endif
ifneq ($(words $(SUBJECT)),1)
  $(call fail,SUBJECT '$(SUBJECT)': a path with spaces is not supported by Make)
endif
S := $(patsubst %/,%,$(SUBJECT))
ifeq ($(wildcard $(S)/.),)
  $(call fail,$(S): no such subject folder)
endif
ifeq ($(wildcard $(S)/mri/.),)
  $(call fail,$(S)/mri: no such folder (the scans mri/pNN.nii.gz are the pipeline's input))
endif
POSES := $(sort $(patsubst $(S)/mri/%.nii.gz,%,$(wildcard $(S)/mri/p[0-9][0-9].nii.gz)))
ifeq ($(POSES),)
  $(call fail,$(S)/mri: no scans pNN.nii.gz)
endif
ifeq ($(filter p00,$(POSES)),)
  $(call fail,$(S)/mri/p00.nii.gz: missing (the neutral pose; the poses found: $(POSES)))
endif
$(foreach t,hseg hsurf hreg hrig htet hsim hskin,$(if $(wildcard $(BIN)/$(t)),,\
  $(call fail,$(BIN)/$(t): no such tool (build with scripts/setup.sh or give BIN=DIR))))
ifneq ($(strip $(CHUNK)),)
  ifeq ($(shell [ "$(CHUNK)" -ge 1 ] 2>/dev/null && echo ok),)
    $(call fail,CHUNK=$(CHUNK): the frames per chunk (a whole number >= 1))
  endif
endif

# ---- Paths (DESIGN.md's subject folder) ---------------------------------------------------

SUM := $(S)/summary
SKEL := $(wildcard $(S)/skeleton.json)
# htet, hsim and hskin read the crease-labelled PLY when there is one.
SKIN := $(firstword $(wildcard $(S)/skin/neutral.ply) $(S)/skin/neutral.obj)
labels = $(1:%=$(S)/seg/%-cancellous.nii.gz)
LABELS := $(call labels,$(POSES))
FULL := $(S)/seg/p00-full.nii.gz
BONES := $(POSES:%=$(SUM)/hsurf-%.json)
TRANSFORMS := $(S)/reg/transforms.json
RIG := $(S)/rig/rig.json
TET := $(S)/tet/summary.json
CHUNKS := $(S)/sim-chunks

# ANIM words: NAME (SUBJECT/anim/NAME.csv) or a CSV file; the output folders are named by its stem.
anim_file = $(if $(filter %.csv,$(1)),$(1),$(S)/anim/$(1).csv)
anim_name = $(basename $(notdir $(call anim_file,$(1))))
ANIM_NAMES := $(foreach a,$(ANIM),$(call anim_name,$(a)))
ifneq ($(words $(ANIM_NAMES)),$(words $(sort $(ANIM_NAMES))))
  $(call fail,ANIM='$(ANIM)': two animations of the same name)
endif
$(foreach a,$(ANIM),$(if $(wildcard $(call anim_file,$(a))),,\
  $(call fail,$(call anim_file,$(a)): no such animation (ANIM=$(a)))))
SIM := $(ANIM_NAMES:%=$(S)/sim/%/frames.csv) $(ANIM_NAMES:%=$(S)/skinning/%/frames.csv)

# Frames of an animation CSV (rows after the header; blank and # lines skipped, as the reader
# does) and its chunks A-B of CHUNK frames (B excluded).
frame_count = $(shell awk '!/^[ \t\r]*$$/ && !/^\#/ {n++} END {print n - 1}' $(1) 2>/dev/null)
chunk_list = $(shell awk -v n=$(call frame_count,$(1)) -v c=$(CHUNK) \
  'BEGIN {for (a = 0; a < n; a += c) printf "%d-%d ", a, (a + c < n ? a + c : n)}')

.PHONY: all seg bones reg rig tet sim pictures check poses chunks pose-task sim-chunk \
  $(POSES:%=seg-%) $(POSES:%=bones-%)
all: seg bones reg rig tet $(if $(ANIM),sim) pictures
seg: $(LABELS) $(FULL)
bones: $(BONES)
reg: $(TRANSFORMS)
rig: $(RIG)
tet: $(TET)
sim: $(SIM)
ifeq ($(strip $(ANIM)),)
	$(call fail,sim: give ANIM='NAME ...' (anim/NAME.csv) or ANIM=FILE.csv)
endif
$(POSES:%=seg-%): seg-%: $(S)/seg/%-cancellous.nii.gz
seg-p00: $(FULL)
$(POSES:%=bones-%): bones-%: $(SUM)/hsurf-%.json

$(SUM):
	mkdir -p $@

# ---- Inputs from outside: a clear message when one is missing ----------------------------

# A pose's seeds: ITK-SNAP's seeds/pNN.nii.gz, else 3D Slicer's seeds/pNN.seg.nrrd (as hseg
# takes them); named as the .nii.gz when neither is there.
seeds_of = $(firstword $(wildcard $(S)/seeds/$(1).nii.gz $(S)/seeds/$(1).seg.nrrd) $(S)/seeds/$(1).nii.gz)
# Rules only for the inputs that are missing: a rule for an existing input would let make -B
# "remake" it, and .DELETE_ON_ERROR then delete it.
MISSING := $(filter-out $(wildcard $(S)/seeds/*.nii.gz $(S)/seeds/*.seg.nrrd),$(foreach p,$(POSES),$(call seeds_of,$(p)))) \
  $(filter-out $(wildcard $(SKIN)),$(SKIN))
.PRECIOUS: $(MISSING)
$(MISSING):
	@echo "pipeline.mk: $@: missing (an input of the pipeline, DESIGN.md's subject folder)" >&2; exit 2

# ---- Stages ---------------------------------------------------------------------------------

# hseg: the cancellous bones of every pose, the full bones of the neutral pose.
$(foreach p,$(POSES),$(eval $(S)/seg/$(p)-cancellous.nii.gz: $(call seeds_of,$(p))))
$(LABELS): $(S)/seg/%-cancellous.nii.gz: $(S)/mri/%.nii.gz $(SKEL) | $(SUM)
	$(BIN)/hseg --subject $(S) --pose $* $(FLAGS) $(HSEG_FLAGS) --summary $(SUM)/hseg-$*.json
$(FULL): $(call labels,p00) $(S)/mri/p00.nii.gz $(SKEL) | $(SUM)
	$(BIN)/hseg --subject $(S) --pose p00 --mode full $(FLAGS) $(HSEG_FLAGS) $(HSEG_FULL_FLAGS) \
	  --summary $(SUM)/hseg-p00-full.json

# hsurf: bones/pNN/cancellous/ (and bones/p00/full/), tracked by its summary.
$(BONES): $(SUM)/hsurf-%.json: $(S)/seg/%-cancellous.nii.gz $(SKEL) | $(SUM)
	$(BIN)/hsurf --subject $(S) --pose $* $(FLAGS) $(HSURF_FLAGS) --summary $@
$(SUM)/hsurf-p00.json: $(FULL)

# hreg: every pose's meshes, and the scans with the neutral labels for its refinement.
$(TRANSFORMS): $(BONES) $(call labels,p00) $(POSES:%=$(S)/mri/%.nii.gz) $(SKEL) | $(SUM)
	$(BIN)/hreg --subject $(S) $(FLAGS) $(HREG_FLAGS) --summary $(SUM)/hreg.json

$(RIG): $(TRANSFORMS) $(SKEL) | $(SUM)
	$(BIN)/hrig fit --subject $(S) $(FLAGS) $(HRIG_FLAGS) --summary $(SUM)/hrig-fit.json

# htet writes tet/ as a whole; tet/summary.json is its own record of the run.
$(TET): $(SKIN) $(SUM)/hsurf-p00.json $(RIG) $(SKEL) | $(SUM)
	$(BIN)/htet --subject $(S) $(FLAGS) $(HTET_FLAGS) --summary $(SUM)/htet.json

# hsim and hskin per animation: $(1) the CSV, $(2) its name. With CHUNK, the chunks are
# secondary: collected (moved) into sim/NAME/ and then gone, without making sim/NAME/ stale.
define sim_rules
SIM_INPUTS_$(2) := $(1) $(TET) $(RIG) $(SKIN) $(SKEL)
ifeq ($(strip $(CHUNK)),)
$(S)/sim/$(2)/frames.csv: $$(SIM_INPUTS_$(2)) | $(SUM)
	$(BIN)/hsim --subject $(S) --anim $(1) $(FLAGS) $(HSIM_FLAGS) --summary $(SUM)/hsim-$(2).json
else
CHUNK_LIST_$(2) := $$(call chunk_list,$(1))
CHUNK_FILES_$(2) := $$(CHUNK_LIST_$(2):%=$(CHUNKS)/$(2)/%.json)
ifeq ($$(CHUNK_LIST_$(2)),)
  $$(call fail,$(1): no frames to chunk (missing or empty))
endif
.SECONDARY: $$(CHUNK_FILES_$(2))
$$(CHUNK_FILES_$(2)): $(CHUNKS)/$(2)/%.json: $$(SIM_INPUTS_$(2))
	$(BIN)/hsim --subject $(S) --anim $(1) --frames $$(subst -,:,$$*) --checkpoint \
	  --out $(CHUNKS)/$(2)/$$* $(FLAGS) $(HSIM_FLAGS) --summary $$@
$(S)/sim/$(2)/frames.csv: $$(CHUNK_FILES_$(2))
	$(PYTHON) $(here)/sim_chunks.py $(CHUNKS)/$(2) $(S)/sim/$(2) $(1) $$(CHUNK_LIST_$(2))
endif
$(S)/skinning/$(2)/frames.csv: $$(SIM_INPUTS_$(2)) | $(SUM)
	$(BIN)/hskin --subject $(S) --anim $(1) $(FLAGS) $(HSKIN_FLAGS) --summary $(SUM)/hskin-$(2).json
endef
$(foreach a,$(ANIM),$(eval $(call sim_rules,$(call anim_file,$(a)),$(call anim_name,$(a)))))

# ---- Pictures (hview, when it is built) -------------------------------------------------------

# One hview run per stage (sim: per animation) into pictures/, each tracked by its summary, then
# the contact sheet of them all. The stages' picture names do not overlap (seg-*, bones-*, reg-*,
# rig*, tet*, sim-NAME-*), so the runs share the folder in parallel. Without hview in BIN the
# target says so and succeeds, with no pictures.
HVIEW := $(wildcard $(BIN)/hview)
PICS := $(S)/pictures
ifneq ($(HVIEW),)
PICTURES := $(foreach s,seg bones reg rig tet,$(SUM)/hview-$(s).json) $(ANIM_NAMES:%=$(SUM)/hview-sim-%.json) \
  $(SUM)/hview-sheet.json
pictures: $(PICTURES)
$(SUM)/hview-seg.json: $(LABELS) $(FULL)
$(SUM)/hview-bones.json: $(BONES)
$(SUM)/hview-reg.json: $(TRANSFORMS)
$(SUM)/hview-rig.json: $(RIG)
$(SUM)/hview-tet.json: $(TET)
$(foreach s,seg bones reg rig tet,$(SUM)/hview-$(s).json): $(SUM)/hview-%.json: | $(SUM)
	$(HVIEW) --subject $(S) --stage $* --out $(PICS) $(FLAGS) $(HVIEW_FLAGS) --summary $@
$(ANIM_NAMES:%=$(SUM)/hview-sim-%.json): $(SUM)/hview-sim-%.json: $(S)/sim/%/frames.csv $(S)/skinning/%/frames.csv | $(SUM)
	$(HVIEW) --subject $(S) --stage sim --anim $* --out $(PICS) $(FLAGS) $(HVIEW_FLAGS) --summary $@
$(SUM)/hview-sheet.json: $(filter-out $(SUM)/hview-sheet.json,$(PICTURES))
	$(HVIEW) --subject $(S) --stage sheet --out $(PICS) $(FLAGS) $(HVIEW_FLAGS) --summary $@
else
PICTURES :=
pictures:
	$(info pictures: hview is not built ($(BIN)/hview): no pictures)
endif

# ---- What the Slurm jobs and the checks use ---------------------------------------------------

# The stage outputs that must exist when the pipeline is done (the pictures' summaries too, when
# hview is built and not left out with HVIEW=), and for each ANIM, a frames.csv row and a mesh
# for every frame in sim/NAME/ and skinning/NAME/.
EXPECTED := $(LABELS) $(FULL) $(POSES:%=$(S)/bones/%/cancellous) $(S)/bones/p00/full \
  $(TRANSFORMS) $(POSES:%=$(S)/reg/%) $(RIG) $(S)/rig/report.csv $(S)/rig/angles.csv \
  $(S)/tet/hand.vtu $(S)/tet/constraints.json $(TET) $(SIM) $(PICTURES)
MESH_DIRS := $(POSES:%=$(S)/bones/%/cancellous) $(S)/bones/p00/full $(POSES:%=$(S)/reg/%)
# $(1) a frames.csv, $(2) the number of frames it must list: counts those with a NAME.obj beside it.
check_frames = [ ! -f $(1) ] || [ "$$(awk -F, 'NR == 1 {for (i = 1; i <= NF; i++) if ($$i == "name") k = i; next} \
  {print $$k}' $(1) | while read -r f; do [ -f $(dir $(1))$$f.obj ] && echo; done | wc -l)" = $(2) ] || \
  { echo "check: $(1): not all $(2) frames have their mesh"; bad=$$((bad + 1)); };
check:
	@bad=0; \
	for f in $(EXPECTED); do [ -e "$$f" ] || { echo "check: missing $$f"; bad=$$((bad + 1)); }; done; \
	for d in $(MESH_DIRS); do [ ! -d "$$d" ] || ls "$$d" | grep -q '\.obj$$' || \
	  { echo "check: no meshes in $$d"; bad=$$((bad + 1)); }; done; \
	$(foreach a,$(ANIM),$(foreach d,sim skinning,$(call check_frames,$(S)/$(d)/$(call anim_name,$(a))/frames.csv,$(call frame_count,$(call anim_file,$(a)))))) \
	if [ $$bad -gt 0 ]; then echo "check: $(S): $$bad outputs missing or incomplete"; exit 1; fi; \
	echo "check: $(S): every output of poses $(POSES)$(if $(ANIM), and animations $(ANIM_NAMES)) is there"

# The poses, and the chunks of the one animation in ANIM (for submit.sh).
poses:
	@echo $(POSES)
chunks:
	@echo $(CHUNK_LIST_$(ANIM_NAMES))

# Slurm array tasks: TASK is the 1-based index into the poses, or into the chunks of the one ANIM.
ifneq ($(strip $(TASK)),)
  ifeq ($(shell [ "$(TASK)" -ge 1 ] 2>/dev/null && echo ok),)
    $(call fail,TASK=$(TASK): a task index >= 1)
  endif
pose-task: $(addprefix bones-,$(word $(TASK),$(POSES)))
	$(if $(word $(TASK),$(POSES)),,$(call fail,TASK=$(TASK): there are $(words $(POSES)) poses))
sim-chunk: $(word $(TASK),$(CHUNK_FILES_$(ANIM_NAMES)))
	$(if $(word $(TASK),$(CHUNK_FILES_$(ANIM_NAMES))),,$(call fail,TASK=$(TASK): not a chunk of ANIM=$(ANIM) with CHUNK=$(CHUNK)))
endif
