/* A C client of the ratbrdf C API (crates/ratbrdf-capi/include/ratbrdf.h):
 * loads a model from a path and from bytes, and a pack; evaluates a fixed
 * set of direction pairs one by one and in batches; checks the error paths;
 * prints every value for the Rust side to compare
 * (crates/ratbrdf-capi/tests/c_client.rs builds and runs it).
 *
 * usage: client MODEL PACK MATERIAL BENCH_PAIRS
 * stdout: "pair i wi_x wi_y wi_z wo_x wo_y wo_z" then "value i ch f_r f_r_cos" lines
 *         (%.17g: exact round trip), then "ok".
 * stderr: the batch throughput. Exit status 0 when every check passed. */
#include "ratbrdf.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static int failures = 0;

#define CHECK(cond, ...)                                   \
    do {                                                   \
        if (!(cond)) {                                     \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
            fprintf(stderr, __VA_ARGS__);                  \
            fprintf(stderr, "\n");                         \
            failures++;                                    \
        }                                                  \
    } while (0)

static unsigned char *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *buf = malloc(n > 0 ? (size_t)n : 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    *len = (size_t)n;
    return buf;
}

static void dir(double theta, double phi, double *out) {
    out[0] = sin(theta) * cos(phi);
    out[1] = sin(theta) * sin(phi);
    out[2] = cos(theta);
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s MODEL PACK MATERIAL BENCH_PAIRS\n", argv[0]);
        return 2;
    }
    const char *model_path = argv[1], *pack_path = argv[2], *material = argv[3];
    size_t bench = (size_t)strtoul(argv[4], NULL, 10);

    RbModel *m = NULL;
    CHECK(rb_model_load(model_path, &m) == RB_STATUS_OK, "load %s: %s", model_path, rb_last_error());
    if (!m) return 1;
    size_t channels = 0;
    CHECK(rb_model_channel_count(m, &channels) == RB_STATUS_OK && channels >= 1, "channel count");

    size_t len = 0;
    unsigned char *bytes = read_file(model_path, &len);
    CHECK(bytes != NULL, "read %s", model_path);
    RbModel *m2 = NULL;
    CHECK(rb_model_from_bytes(bytes, len, &m2) == RB_STATUS_OK, "from bytes: %s", rb_last_error());
    free(bytes);

    /* The pairs: light at 7 incidences, views on a 13 x 12 grid (some below
     * the surface and some far outside any fitted domain). */
    const double pi = 3.14159265358979323846;
    size_t n = 7 * 13 * 12, k = 0;
    double *wi = malloc(3 * n * sizeof(double)), *wo = malloc(3 * n * sizeof(double));
    for (int a = 0; a < 7; a++)
        for (int b = 0; b < 13; b++)
            for (int c = 0; c < 12; c++, k++) {
                dir(a * pi / 2.0 * 0.95 / 6.0, 0.0, wi + 3 * k);
                dir(b * pi / 12.0 * 1.1 - 0.1, c * 2.0 * pi / 12.0, wo + 3 * k);
            }

    double *batch = malloc(n * sizeof(double)), *batch_cos = malloc(n * sizeof(double));
    double *all = malloc(n * channels * sizeof(double)), *one = malloc(channels * sizeof(double));
    for (size_t i = 0; i < n; i++)
        printf("pair %zu %.17g %.17g %.17g %.17g %.17g %.17g\n", i, wi[3 * i], wi[3 * i + 1], wi[3 * i + 2],
               wo[3 * i], wo[3 * i + 1], wo[3 * i + 2]);
    CHECK(rb_model_eval_channels_batch(m, wi, wo, n, all) == RB_STATUS_OK, "channels batch: %s", rb_last_error());
    for (size_t ch = 0; ch < channels; ch++) {
        CHECK(rb_model_eval_batch(m, ch, wi, wo, n, batch) == RB_STATUS_OK, "batch: %s", rb_last_error());
        CHECK(rb_model_eval_cos_batch(m, ch, wi, wo, n, batch_cos) == RB_STATUS_OK, "cos batch: %s", rb_last_error());
        for (size_t i = 0; i < n; i++) {
            double f = -1.0, fc = -1.0, f2 = -1.0;
            CHECK(rb_model_eval(m, ch, wi + 3 * i, wo + 3 * i, &f) == RB_STATUS_OK, "eval: %s", rb_last_error());
            CHECK(rb_model_eval_cos(m, ch, wi + 3 * i, wo + 3 * i, &fc) == RB_STATUS_OK, "eval cos");
            CHECK(rb_model_eval(m2, ch, wi + 3 * i, wo + 3 * i, &f2) == RB_STATUS_OK, "eval m2");
            CHECK(memcmp(&f, batch + i, sizeof f) == 0, "pair %zu: batch %.17g != single %.17g", i, batch[i], f);
            CHECK(memcmp(&fc, batch_cos + i, sizeof fc) == 0, "pair %zu: cos batch differs", i);
            CHECK(memcmp(&f, &f2, sizeof f) == 0, "pair %zu: model from bytes differs", i);
            CHECK(memcmp(&f, all + i * channels + ch, sizeof f) == 0, "pair %zu: channels batch differs", i);
            CHECK(isfinite(f), "pair %zu: f_r = %g", i, f); /* may be < 0 between samples: P >= 0 is not imposed */
            if (wo[3 * i + 2] <= 0.0) CHECK(f == 0.0, "pair %zu below the surface: %g", i, f);
            printf("value %zu %zu %.17g %.17g\n", i, ch, f, fc);
        }
    }
    CHECK(rb_model_eval_channels(m, wi, wo, one, channels) == RB_STATUS_OK, "eval channels");
    CHECK(memcmp(one, all, channels * sizeof(double)) == 0, "eval channels differs from the batch");

    /* Error paths: a status, a message, outputs untouched. */
    RbModel *none = NULL;
    CHECK(rb_model_load("/nonexistent/dir/model.rbrdf", &none) == RB_STATUS_IO && none == NULL, "missing file");
    CHECK(strstr(rb_last_error(), "/nonexistent/dir/model.rbrdf") != NULL, "message names the file: %s", rb_last_error());
    const unsigned char junk[] = "not a model";
    CHECK(rb_model_from_bytes(junk, sizeof junk, &none) == RB_STATUS_FORMAT && none == NULL, "junk bytes");
    CHECK(strlen(rb_last_error()) > 0, "junk has a message");
    double v = 42.0;
    CHECK(rb_model_eval(m, channels, wi, wo, &v) == RB_STATUS_CHANNEL && v == 42.0, "channel out of range");
    CHECK(rb_model_eval(NULL, 0, wi, wo, &v) == RB_STATUS_NULL_ARGUMENT, "null model");
    CHECK(rb_model_eval(m, 0, NULL, wo, &v) == RB_STATUS_NULL_ARGUMENT, "null wi");
    CHECK(rb_model_eval_channels(m, wi, wo, one, 0) == RB_STATUS_INVALID_ARGUMENT, "short output");
    CHECK(rb_model_load(NULL, &none) == RB_STATUS_NULL_ARGUMENT, "null path");
    rb_model_free(NULL);

    /* Pack: look a material up, free the pack, the model stays usable. */
    RbPack *p = NULL;
    CHECK(rb_pack_load(pack_path, &p) == RB_STATUS_OK, "pack %s: %s", pack_path, rb_last_error());
    size_t count = 0;
    CHECK(rb_pack_material_count(p, &count) == RB_STATUS_OK && count >= 1, "material count");
    int seen = 0;
    for (size_t i = 0; i < count; i++) {
        const char *name = NULL;
        CHECK(rb_pack_material_name(p, i, &name) == RB_STATUS_OK && name != NULL, "name %zu", i);
        if (name && strcmp(name, material) == 0) seen = 1;
    }
    CHECK(seen, "material %s listed", material);
    RbModel *pm = NULL;
    CHECK(rb_pack_get(p, material, &pm) == RB_STATUS_OK, "get %s: %s", material, rb_last_error());
    CHECK(rb_pack_get(p, "no-such-material", &none) == RB_STATUS_NOT_FOUND && none == NULL, "unknown material");
    CHECK(strstr(rb_last_error(), material) != NULL, "message lists the materials: %s", rb_last_error());
    rb_pack_free(p);
    for (size_t i = 0; i < n; i += 37) {
        double a = 0, b = 1;
        CHECK(rb_model_eval(pm, 0, wi + 3 * i, wo + 3 * i, &a) == RB_STATUS_OK, "pack model eval");
        CHECK(rb_model_eval(m, 0, wi + 3 * i, wo + 3 * i, &b) == RB_STATUS_OK, "model eval");
        CHECK(memcmp(&a, &b, sizeof a) == 0, "pack material differs from the model at pair %zu", i);
    }
    rb_model_free(pm);

    /* Throughput of the batch path: BENCH_PAIRS pairs, best of 3. */
    if (bench > 0) {
        double *bi = malloc(3 * bench * sizeof(double)), *bo = malloc(3 * bench * sizeof(double));
        double *bv = malloc(bench * sizeof(double));
        for (size_t i = 0; i < bench; i++) {
            memcpy(bi + 3 * i, wi + 3 * (i % n), 3 * sizeof(double));
            memcpy(bo + 3 * i, wo + 3 * (i % n), 3 * sizeof(double));
        }
        double best = 1e300;
        for (int r = 0; r < 3; r++) {
            double t0 = now();
            CHECK(rb_model_eval_batch(m, 0, bi, bo, bench, bv) == RB_STATUS_OK, "bench batch");
            double t = now() - t0;
            if (t < best) best = t;
        }
        fprintf(stderr, "batch: %zu pairs in %.4f s: %.1f M pairs/s\n", bench, best, bench / best / 1e6);
        free(bi);
        free(bo);
        free(bv);
    }

    free(wi);
    free(wo);
    free(batch);
    free(batch_cos);
    free(all);
    free(one);
    rb_model_free(m);
    rb_model_free(m2);
    if (failures) {
        fprintf(stderr, "%d check(s) failed\n", failures);
        return 1;
    }
    printf("ok\n");
    return 0;
}
