# Generate the exact moment propagator of a spec with treeringc and build it; for the Dubins car (the
# default SPEC), also build a small C program on it and run it. Any spec works: `make SPEC=my.yaml` builds
# $(GEN)/NAME.o, NAME being the spec's `name`. `make` rebuilds only what changed:
#   - treeringc reruns when the spec (or a --templates file) changes: the depfile it writes says so;
#   - it rewrites dubins.c / dubins.h only when their content changes (a touched spec, an edited comment
#     leave them untouched), so the C compiler runs only when the generated code really changed.
# Needs GNU Make >= 4.3 (grouped targets `&:`).

TREERINGC ?= treeringc
SPEC      ?= ../../specs/dubins.yaml
GEN       ?= generated
CC        ?= cc
CFLAGS    ?= -O2 -std=c99 -Wall -Wextra -Werror -pedantic

# The generated files are named after the spec's `name`, which treeringc reports without compiling.
NAME := $(basename $(notdir $(firstword $(shell $(TREERINGC) compile $(SPEC) --lang c -o $(GEN) --list-outputs))))
ifeq ($(NAME),)
$(error treeringc could not read $(SPEC): run `$(TREERINGC) compile $(SPEC) --lang c` to see why)
endif

.PHONY: all run clean
# the car program is written for the Dubins car; any other spec builds its object file
all: $(if $(filter dubins,$(NAME)),run,$(GEN)/$(NAME).o)

# No prerequisites here on purpose: the depfile of the previous run lists them (the spec, and the template
# directory and files when --templates is given), the way `cc -MMD` depfiles list headers.
$(GEN)/$(NAME).c $(GEN)/$(NAME).h &:
	$(TREERINGC) compile $(SPEC) --lang c -o $(GEN) --depfile $(GEN)/$(NAME).d
-include $(GEN)/$(NAME).d

$(GEN)/$(NAME).o: $(GEN)/$(NAME).c $(GEN)/$(NAME).h
	$(CC) $(CFLAGS) -c $(GEN)/$(NAME).c -o $@

car.o: car.c $(GEN)/dubins.h
	$(CC) $(CFLAGS) -I$(GEN) -c car.c -o $@

car: car.o $(GEN)/dubins.o
	$(CC) $(CFLAGS) car.o $(GEN)/dubins.o -o $@ -lm

run: car
	./car

clean:
	rm -rf $(GEN) car car.o
