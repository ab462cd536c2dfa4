/* Runs the host test programs (test/run_vectors.c, test/test_rig.c) on the QEMU board with ARM
 * semihosting: newlib's librdimon turns printf/fopen/exit into semihosting calls that QEMU serves
 * from the host (-semihosting-config enable=on,target=native). This file replaces the firmware's
 * entry: it asks QEMU for the command line (SYS_GET_CMDLINE), splits it into argv and calls the
 * test's main(argc, argv); exit() then hands the status back to QEMU as its exit code. */
#include <stdint.h>
#include <stdlib.h>

#include "board.h"

extern void initialise_monitor_handles(void);
extern int main(int argc, char **argv);

#define SYS_GET_CMDLINE 0x15
#define MAX_ARGS 8

static int semihost(int op, void *arg) {
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void board_early_safe(void) {}
void _init(void) {} /* newlib's exit() runs the (empty) fini array, then _fini */
void _fini(void) {}
void board_safe_state(void) {}

void startup_entry(void) {
    static char line[256];
    static char *argv[MAX_ARGS + 1];
    struct { char *buf; int len; } block = {line, (int)sizeof line - 1};
    int argc = 0;
    initialise_monitor_handles();
    if (semihost(SYS_GET_CMDLINE, &block) == 0) {
        line[block.len] = 0;
        for (char *p = line; *p && argc < MAX_ARGS;) {
            while (*p == ' ') *p++ = 0;
            if (!*p) break;
            argv[argc++] = p;
            while (*p && *p != ' ') p++;
        }
    }
    exit(main(argc, argv));
}
