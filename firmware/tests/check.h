/* check.h - the unit-test runner's assertions (no units). */
#ifndef FW_CHECK_H
#define FW_CHECK_H
#include <stdio.h>
extern int fw_checks_passed, fw_checks_failed;
#define CHECK(cond) do { if (cond) { fw_checks_passed++; } else { fw_checks_failed++; \
    printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond); } } while (0)
#define CHECK_NEAR(a, b, tol) CHECK(((a) - (b)) <= (tol) && ((b) - (a)) <= (tol))
void test_protocol(void);
void test_header(void);
void test_player(void);
void test_pid_limits(void);
void test_supervisor_faults(void);
void test_controller(void);
void test_stream(void);
void test_streamed(void);
void test_due_adapter(void);
#endif
