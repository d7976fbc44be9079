/* params: defaults, set by name with range/whole checks, parameter file parsing. */
#include <string.h>

#include "fh_err.h"
#include "fh_test.h"
#include "params.h"

static void test_defaults_and_set(void)
{
    struct param_set ps;
    params_defaults(&ps);
    CHECK_NEAR(ps.values[PARAM_PERIOD_S], 1e-4, 1e-11);
    CHECK_NEAR(ps.values[PARAM_G_DOB_RAD_PER_S], 1500.0, 0.0);
    CHECK_NEAR(ps.values[PARAM_WATCHDOG_TICKS], 20.0, 0.0);
    enum param_id id;
    CHECK_EQ_INT(params_find("lead_gain", &id), FH_OK);
    CHECK_EQ_INT(id, PARAM_LEAD_GAIN);
    CHECK_EQ_INT(params_find("nope", &id), FH_ERR_UNKNOWN_KEY);
    CHECK_EQ_INT(params_set(&ps, PARAM_I_MAX_A, 5.0f), FH_OK);
    CHECK_EQ_INT(params_set(&ps, PARAM_I_MAX_A, 500.0f), FH_ERR_RANGE);
    CHECK_EQ_INT(params_set(&ps, PARAM_I_MAX_A, NAN), FH_ERR_RANGE);
    CHECK_EQ_INT(params_set(&ps, PARAM_WATCHDOG_TICKS, 2.5f), FH_ERR_NOT_WHOLE);
    CHECK_NEAR(ps.values[PARAM_I_MAX_A], 5.0, 0.0);

    char msg[128];
    CHECK_EQ_INT(params_set_text(&ps, "g_rfob_rad_per_s", "800", msg, sizeof msg), FH_OK);
    CHECK_NEAR(ps.values[PARAM_G_RFOB_RAD_PER_S], 800.0, 0.0);
    CHECK_EQ_INT(params_set_text(&ps, "g_rfob_rad_per_s", "2e6", msg, sizeof msg), FH_ERR_RANGE);
    CHECK(strstr(msg, "g_rfob_rad_per_s") != NULL && strstr(msg, "outside") != NULL);
    CHECK_EQ_INT(params_set_text(&ps, "g_rfob_rad_per_s", "fast", msg, sizeof msg), FH_ERR_PARSE);
    CHECK(strstr(msg, "not a number") != NULL);
    CHECK_EQ_INT(params_set_text(&ps, "lead_enabled", "0.5", msg, sizeof msg), FH_ERR_NOT_WHOLE);
    CHECK(strstr(msg, "lead_enabled") != NULL);
    CHECK_EQ_INT(params_set_text(&ps, "bogus", "1", msg, sizeof msg), FH_ERR_UNKNOWN_KEY);
    CHECK(strstr(msg, "bogus") != NULL);
    CHECK_EQ_INT(params_set_text(&ps, "i_max_a", "1e300", msg, sizeof msg), FH_ERR_RANGE);
    CHECK_NEAR(ps.values[PARAM_G_RFOB_RAD_PER_S], 800.0, 0.0);   /* unchanged by failures */
}

static void test_parse(void)
{
    struct param_set ps;
    params_defaults(&ps);
    const char *good =
        "# Table 1\n"
        "\n"
        "kt_rfob_n_per_a = 12.0   # 0.8 Kt\n"
        "  mass_rfob_kg=0.8\r\n"
        "lead_enabled = 1\n"
        "period_s = 5.56e-5";   /* no trailing newline */
    char msg[160];
    unsigned line = 0;
    CHECK_EQ_INT(params_parse(&ps, good, strlen(good), msg, sizeof msg, &line), FH_OK);
    CHECK_NEAR(ps.values[PARAM_KT_RFOB_N_PER_A], 12.0, 0.0);
    CHECK_NEAR(ps.values[PARAM_MASS_RFOB_KG], 0.8, 1e-7);
    CHECK_NEAR(ps.values[PARAM_LEAD_ENABLED], 1.0, 0.0);
    CHECK_NEAR(ps.values[PARAM_PERIOD_S], 5.56e-5, 1e-11);

    const char *bad_range = "lead_enabled = 1\n# ok\ng_dob_rad_per_s = 0.5\n";
    CHECK_EQ_INT(params_parse(&ps, bad_range, strlen(bad_range), msg, sizeof msg, &line),
                 FH_ERR_RANGE);
    CHECK_EQ_INT(line, 3);
    CHECK(strncmp(msg, "line 3: g_dob_rad_per_s", 23) == 0);

    const char *no_eq = "lead_enabled 1\n";
    CHECK_EQ_INT(params_parse(&ps, no_eq, strlen(no_eq), msg, sizeof msg, &line), FH_ERR_PARSE);
    CHECK_EQ_INT(line, 1);
    CHECK(strstr(msg, "line 1") != NULL);
    const char *no_val = "\n\nlead_gain =   # nothing\n";
    CHECK_EQ_INT(params_parse(&ps, no_val, strlen(no_val), msg, sizeof msg, &line), FH_ERR_PARSE);
    CHECK_EQ_INT(line, 3);
    CHECK(strstr(msg, "lead_gain") != NULL);
    const char *unknown = "wibble = 3\n";
    CHECK_EQ_INT(params_parse(&ps, unknown, strlen(unknown), msg, sizeof msg, &line),
                 FH_ERR_UNKNOWN_KEY);
    CHECK(strstr(msg, "wibble") != NULL);
    const char *junk = "i_max_a = 3A\n";
    CHECK_EQ_INT(params_parse(&ps, junk, strlen(junk), msg, sizeof msg, &line), FH_ERR_PARSE);
    const char *whole = "status_decimation = 10.5\n";
    CHECK_EQ_INT(params_parse(&ps, whole, strlen(whole), msg, sizeof msg, &line),
                 FH_ERR_NOT_WHOLE);
    CHECK_EQ_INT(params_parse(NULL, whole, strlen(whole), msg, sizeof msg, &line), FH_ERR_INVAL);
    /* a message buffer is optional */
    CHECK_EQ_INT(params_parse(&ps, junk, strlen(junk), NULL, 0, NULL), FH_ERR_PARSE);
}

int main(void)
{
    test_defaults_and_set();
    test_parse();
    return fh_test_done("test_params");
}
