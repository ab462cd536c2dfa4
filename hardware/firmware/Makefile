# Host build of the rig firmware's portable part (codec, SMC, PWM map, state machine) and its
# tests. `make check VECTORS=../vectors/protocol_vectors.json` builds into $(BUILD) and runs both.
CC ?= gcc
BUILD ?= build
VECTORS ?= ../vectors/protocol_vectors.json
# -ffp-contract=off: no fused multiply-add, so the SMC rounds like the host reference.
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off
CPPFLAGS += -Iinclude -Iport/host -Itest
LDLIBS += -lm

CORE = src/pj_codec.c src/pj_smc.c src/pj_pwm.c

all: $(BUILD)/run_vectors $(BUILD)/test_rig

$(BUILD)/run_vectors: test/run_vectors.c test/json_min.c $(CORE) | $(BUILD)
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ $^ $(LDLIBS)

$(BUILD)/test_rig: test/test_rig.c src/pj_rig.c port/host/hal_host.c $(CORE) | $(BUILD)
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ $^ $(LDLIBS)

$(BUILD):
	mkdir -p $@

check: all
	$(BUILD)/run_vectors $(VECTORS)
	$(BUILD)/test_rig

clean:
	rm -rf $(BUILD)

.PHONY: all check clean
