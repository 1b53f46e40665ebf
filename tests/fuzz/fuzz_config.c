/* Fuzz target: the configuration parser of `tinyq train` (tools/tinyq/train_cfg.c, libinih):
 * the input as a --config file (train_cfg_read_file), as the config text a checkpoint carries
 * (train_cfg_read_text) and as a whole checkpoint blob "episode E\n" + text
 * (train_cfg_read_blob). Checked: a refusal has a message (naming the file for a file); a text
 * with a NUL byte is refused; a file and the same text give the same verdict and, accepted,
 * the same config; an accepted config written back (train_cfg_write) reads back to the same
 * values and passes the range checks again, when it passed them; a blob accepted has E >= 1 and passes the range checks. */
#include <string.h>
#include <unistd.h>

#include "fuzz.h"
#include "../../tools/tinyq/train_cfg.c"

static char tmp_path[64];

/* the same values (both start from train_cfg_default, which memsets); the "key was given"
 * flags are not values: a config written back names every key that applies */
static int same(const train_cfg *a, const train_cfg *b)
{
    train_cfg x = *a, y = *b;
    x.fx_key_set = y.fx_key_set = x.kernels_set = y.kernels_set = 0;
    return memcmp(&x, &y, sizeof x) == 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *text = (const char *)data;
    char err[700] = "";
    /* as a file */
    if (!tmp_path[0]) {
        snprintf(tmp_path, sizeof tmp_path, "/tmp/tinyq_fuzz_config.%ld", (long)getpid());
    }
    FILE *f = fopen(tmp_path, "wb");
    FUZZ_CHECK(f != NULL);
    FUZZ_CHECK(fwrite(data, 1, size, f) == size);
    fclose(f);
    train_cfg fc = train_cfg_default();
    int file_ok = train_cfg_read_file(&fc, tmp_path, err, sizeof err);
    unlink(tmp_path);
    if (!file_ok)
        FUZZ_CHECK(strncmp(err, tmp_path, strlen(tmp_path)) == 0);
    /* as text */
    train_cfg tc = train_cfg_default();
    err[0] = '\0';
    int text_ok = train_cfg_read_text(&tc, text, size, err, sizeof err);
    if (!text_ok)
        FUZZ_CHECK(err[0] != '\0');
    int has_nul = memchr(data, '\0', size) != NULL;
    FUZZ_CHECK(!has_nul || (!text_ok && !file_ok));
    FUZZ_CHECK(file_ok == text_ok);
    if (text_ok) {
        FUZZ_ACCEPTED();
        FUZZ_CHECK(same(&fc, &tc));
        char *out = NULL;
        size_t len = 0;
        FILE *m = open_memstream(&out, &len);
        FUZZ_CHECK(m != NULL);
        train_cfg_write(m, &tc);
        fclose(m);
        train_cfg back = train_cfg_default();
        FUZZ_CHECK(train_cfg_read_text(&back, out, len, err, sizeof err));
        /* a config that passes the range checks (the only kind tinyq train writes) is written
         * so that it reads back to the same values and passes them again (train_cfg_write
         * leaves out the keys of the other numeric format, which the checks refuse) */
        if (train_cfg_check(&tc, err, sizeof err))
            FUZZ_CHECK(same(&back, &tc) && train_cfg_check(&back, err, sizeof err));
        free(out);
    }
    /* as a checkpoint's blob */
    train_cfg bc;
    long episode = 0;
    err[0] = '\0';
    if (train_cfg_read_blob(&bc, &episode, text, size, err, sizeof err)) {
        FUZZ_ACCEPTED();
        FUZZ_CHECK(episode >= 1 && train_cfg_check(&bc, err, sizeof err) && !has_nul);
    } else
        FUZZ_CHECK(err[0] != '\0');
    return 0;
}
