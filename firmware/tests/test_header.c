/* test_header.c - the start-up check accepts the compiled-in test header and refuses what it
 * does not understand: another format, a bad hash, no PASS, rows outside the limits or too fast. */
#include "check.h"
#include "schedule_flash.h"

static const int32_t rows_bad[2][FW_MOTORS] = {{0, 0, 0, 0, 0, 0, 0, 0, 0}, {0, 0, 0, 0, 0, 0, 0, 0, 50}};
static const uint32_t t_bad[2] = {0, 100};

void test_header(void)
{
    const fw_schedule *s = fw_flash_schedule();
    int32_t row, motor;
    CHECK(fw_header_check(s, &row, &motor) == FW_HEADER_OK);
    fw_schedule b = *s;
    b.format = 1;
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_FORMAT);
    b = *s; b.plan_sha256 = "843cf049408fe9248c16d01e44b339e9fba628766f4b5a15b644e1719ec2ca4";  /* 63 digits */
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_HASH);
    b = *s; b.scene_sha256 = "843CF049408FE9248C16D01E44B339E9FBA628766F4B5A15B644E1719EC2CA40";
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_HASH);
    b = *s; b.verdict = "FAIL";
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_VERDICT);
    b = *s; b.motors = 8;
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_SHAPE);
    b = *s; b.steps = 2; b.counts = rows_bad; b.t_ms = t_bad;   /* 50 counts in 100 ms at 200 counts/s */
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_ROW_RATE && row == 1 && motor == 8);
    int32_t cmin[FW_MOTORS] = {0, 0, 0, 0, 0, 0, 0, 0, 60};
    b.count_min = cmin;
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_ROW_RANGE && row == 0 && motor == 8);
    b = *s;
    uint32_t t_back[4] = {0, 100, 100, 300};
    b.t_ms = t_back;
    CHECK(fw_header_check(&b, &row, &motor) == FW_HEADER_TIME && row == 2);
}
