# Generate the exact moment propagator of the Dubins car with treeringc, build a small C program on it and
# run it. `make` rebuilds only what changed:
#   - treeringc reruns when the spec (or a --templates file) changes: the depfile it writes says so;
#   - it rewrites dubins.c / dubins.h only when their content changes (a touched spec, an edited comment
#     leave them untouched), so the C compiler runs only when the generated code really changed.
# Needs GNU Make >= 4.3 (grouped targets `&:`).

TREERINGC ?= treeringc
SPEC      ?= ../../specs/dubins.yaml
GEN       ?= generated
CC        ?= cc
CFLAGS    ?= -O2 -std=c99 -Wall -Wextra -Werror -pedantic

.PHONY: all run clean
all: run

# No prerequisites here on purpose: the depfile of the previous run lists them (the spec, and the template
# directory and files when --templates is given), the way `cc -MMD` depfiles list headers.
$(GEN)/dubins.c $(GEN)/dubins.h &:
	$(TREERINGC) compile $(SPEC) --lang c -o $(GEN) --depfile $(GEN)/dubins.d
-include $(GEN)/dubins.d

$(GEN)/dubins.o: $(GEN)/dubins.c $(GEN)/dubins.h
	$(CC) $(CFLAGS) -c $(GEN)/dubins.c -o $@

car.o: car.c $(GEN)/dubins.h
	$(CC) $(CFLAGS) -I$(GEN) -c car.c -o $@

car: car.o $(GEN)/dubins.o
	$(CC) $(CFLAGS) car.o $(GEN)/dubins.o -o $@ -lm

run: car
	./car

clean:
	rm -rf $(GEN) car car.o
