/* run_tests.c - the plain unit-test runner of the firmware core: prints "N passed, N failed"
 * and exits non-zero on any failure (host, and QEMU mps2-an385 through semihosting). */
#include "check.h"

int fw_checks_passed, fw_checks_failed;

int main(void)
{
    test_protocol();
    test_header();
    test_player();
    test_pid_limits();
    test_supervisor_faults();
    test_controller();
    test_stream();
    test_streamed();
    test_due_adapter();
    printf("%d passed, %d failed\n", fw_checks_passed, fw_checks_failed);
    return fw_checks_failed ? 1 : 0;
}
