/* The C ABI from a C (and C++) program: encode a real mesh, decode it at several budgets,
 * feed it byte by byte through the incremental decoder, and check the error paths.
 * Usage: sdv_test MESH.ply SCRATCH_DIR [quick] (quick: without the slow quality-target test).
 * Compiled by tests/c_api.rs with
 * -std=c99 -Wall -Wextra -Werror -pedantic (and as C++), run under valgrind. */
#include "sdv.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;
static int checks = 0;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        checks++;                                                                      \
        if (!(cond)) {                                                                 \
            failures++;                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s (last error: %s)\n", __FILE__,    \
                    __LINE__, #cond, sdv_last_error());                                \
        }                                                                              \
    } while (0)

#define CHECK_STATUS(call, want)                                                       \
    do {                                                                               \
        sdv_status got_ = (call);                                                      \
        checks++;                                                                      \
        if (got_ != (want)) {                                                          \
            failures++;                                                                \
            fprintf(stderr, "%s:%d: %s gave %s, expected %s (last error: %s)\n",       \
                    __FILE__, __LINE__, #call, sdv_status_name(got_),                  \
                    sdv_status_name(want), sdv_last_error());                          \
        }                                                                              \
    } while (0)

/* The last error is set and mentions `needle`. */
static int error_mentions(const char *needle) {
    const char *e = sdv_last_error();
    return e != NULL && strstr(e, needle) != NULL;
}

/* Root-mean-square difference of two volumes on the same grid, or -1. */
static double rms_diff(const sdv_volume *a, const sdv_volume *b) {
    size_t n = sdv_volume_sample_count(a), i;
    const float *x = sdv_volume_samples(a), *y = sdv_volume_samples(b);
    double s = 0.0;
    if (n == 0 || n != sdv_volume_sample_count(b) || x == NULL || y == NULL) {
        return -1.0;
    }
    for (i = 0; i < n; i++) {
        double d = (double)x[i] - (double)y[i];
        s += d * d;
    }
    return sqrt(s / (double)n);
}

/* Every index of `m` is in range and every position finite. */
static int mesh_ok(const sdv_mesh *m) {
    size_t nv = sdv_mesh_vertex_count(m), nt = sdv_mesh_triangle_count(m), i;
    const float *p = sdv_mesh_positions(m);
    const uint32_t *t = sdv_mesh_indices(m);
    if (nt == 0 || nv == 0 || p == NULL || t == NULL) {
        return 0;
    }
    for (i = 0; i < 3 * nt; i++) {
        if (t[i] >= nv) {
            return 0;
        }
    }
    for (i = 0; i < 3 * nv; i++) {
        if (!(p[i] == p[i]) || p[i] > 1e30f || p[i] < -1e30f) {
            return 0;
        }
    }
    return 1;
}

static void test_versions(void) {
    sdv_decoder *dec = (sdv_decoder *)1;
    sdv_encode_options opts;
    CHECK(sdv_abi_version() == SDV_ABI_VERSION);
    CHECK(sdv_version() == 0x000100u);
    CHECK(sdv_version() ==
          ((SDV_VERSION_MAJOR << 16) | (SDV_VERSION_MINOR << 8) | SDV_VERSION_PATCH));
    CHECK(strcmp(sdv_version_string(), "0.1.0") == 0);
    CHECK(strcmp(sdv_status_name(SDV_ERR_ABI), "SDV_ERR_ABI") == 0);
    CHECK(sdv_status_name(12345) != NULL);
    /* A different major, or a newer minor, is refused. */
    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION + 0x100, &dec), SDV_ERR_ABI);
    CHECK(dec == NULL);
    CHECK(error_mentions("ABI version"));
    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION + 1, &dec), SDV_ERR_ABI);
    CHECK_STATUS(sdv_encode_options_init(0, &opts), SDV_ERR_ABI);
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION - 0x100, (const uint8_t *)"x", 1, &dec),
                 SDV_ERR_ABI);
    CHECK(dec == NULL);
}

static void test_null_arguments(void) {
    sdv_buffer *buf = (sdv_buffer *)1;
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = (sdv_mesh *)1;
    sdv_volume *vol = NULL;
    sdv_info info;
    sdv_grid grid;
    const float tri[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint32_t idx[3] = {0, 1, 2};

    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, tri, 3, idx, 1, NULL, NULL), SDV_ERR_NULL);
    CHECK(error_mentions("out is NULL"));
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, NULL, 3, idx, 1, NULL, &buf), SDV_ERR_NULL);
    CHECK(buf == NULL);
    CHECK(error_mentions("positions"));
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, tri, 3, NULL, 1, NULL, &buf), SDV_ERR_NULL);
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, NULL, 0, NULL, 0, NULL, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("no triangles"));
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, tri, (size_t)-1, idx, 1, NULL, &buf),
                 SDV_ERR_TOO_LARGE);
    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, NULL), SDV_ERR_NULL);
    CHECK_STATUS(sdv_encode_volume(SDV_ABI_VERSION, NULL, tri, 9, NULL, &buf), SDV_ERR_NULL);
    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION, NULL), SDV_ERR_NULL);
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, NULL, 10, &dec), SDV_ERR_NULL);
    CHECK(dec == NULL);
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, NULL, 0, &dec), SDV_ERR_TRUNCATED);
    CHECK(dec == NULL);
    CHECK_STATUS(sdv_decoder_append(NULL, (const uint8_t *)idx, 1), SDV_ERR_NULL);
    CHECK_STATUS(sdv_decoder_info(NULL, &info), SDV_ERR_NULL);
    CHECK_STATUS(sdv_decoder_decode(NULL, SDV_BUDGET_ALL, 0, 0, &mesh, &vol, NULL),
                 SDV_ERR_NULL);
    CHECK(mesh == NULL && vol == NULL);
    CHECK_STATUS(sdv_mesh_read_file(SDV_ABI_VERSION, NULL, &mesh), SDV_ERR_NULL);
    CHECK_STATUS(sdv_mesh_read_file(SDV_ABI_VERSION, "/nonexistent/x.ply", &mesh), SDV_ERR_IO);
    CHECK_STATUS(sdv_mesh_read_file(SDV_ABI_VERSION, "x.unknown", &mesh),
                 SDV_ERR_NOT_SUPPORTED);
    CHECK_STATUS(sdv_mesh_write_file(NULL, "x.ply"), SDV_ERR_NULL);
    CHECK_STATUS(sdv_volume_grid(NULL, &grid), SDV_ERR_NULL);
    CHECK_STATUS(sdv_volume_extract_mesh(NULL, 0.0f, &mesh), SDV_ERR_NULL);
    CHECK(sdv_mesh_vertex_count(NULL) == 0);
    CHECK(sdv_mesh_triangle_count(NULL) == 0);
    CHECK(sdv_mesh_positions(NULL) == NULL);
    CHECK(sdv_mesh_indices(NULL) == NULL);
    CHECK(sdv_buffer_data(NULL) == NULL);
    CHECK(sdv_buffer_size(NULL) == 0);
    CHECK(sdv_volume_samples(NULL) == NULL);
    CHECK(sdv_volume_sample_count(NULL) == 0);
    sdv_mesh_free(NULL);
    sdv_buffer_free(NULL);
    sdv_volume_free(NULL);
    sdv_decoder_free(NULL);
    CHECK(sdv_last_error() != NULL);
    {
        /* The message buffer is overwritten in place, never freed: an old pointer stays valid
         * (as when a printf's arguments are evaluated in either order). */
        const char *before = sdv_last_error();
        CHECK_STATUS(sdv_decoder_append(NULL, NULL, 0), SDV_ERR_NULL);
        CHECK(before == sdv_last_error() && strstr(before, "dec is NULL") != NULL);
    }
}

static void test_bad_options(const sdv_mesh *mesh) {
    sdv_encode_options opts;
    sdv_buffer *buf = NULL;
    const float *p = sdv_mesh_positions(mesh);
    const uint32_t *t = sdv_mesh_indices(mesh);
    size_t nv = sdv_mesh_vertex_count(mesh), nt = sdv_mesh_triangle_count(mesh);
    uint32_t bad[3] = {0, 1, 0};

    bad[2] = (uint32_t)nv; /* one past the last vertex */
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, bad, 1, NULL, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("triangle 0"));
    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    opts.sign = 7;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("sign"));
    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    opts.resolution = 0;
    opts.cell = -1.0;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    opts.resolution = 3;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("resolution"));
    opts.resolution = 32;
    opts.max_bytes = 10; /* smaller than the headers */
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    CHECK(buf == NULL);
}

/* Opens `data` and decodes all of it, or returns the status. */
static sdv_status open_and_decode(const uint8_t *data, size_t size) {
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = NULL;
    sdv_status st = sdv_decoder_open(SDV_ABI_VERSION, data, size, &dec);
    if (st == SDV_OK) {
        st = sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 1, &mesh, NULL, NULL);
    }
    sdv_mesh_free(mesh);
    sdv_decoder_free(dec);
    return st;
}

static void test_corrupt(const uint8_t *file, size_t size, size_t header_bytes) {
    uint8_t *copy = (uint8_t *)malloc(size);
    size_t i;
    if (copy == NULL) {
        CHECK(copy != NULL);
        return;
    }
    CHECK_STATUS(open_and_decode((const uint8_t *)"not an sdv file", 15), SDV_ERR_INVALID);
    CHECK(error_mentions("signature"));
    CHECK_STATUS(open_and_decode(file, 20), SDV_ERR_TRUNCATED);
    CHECK(error_mentions("shorter than its header"));
    CHECK_STATUS(open_and_decode(file, header_bytes - 8), SDV_ERR_TRUNCATED);
    {
        char want[64];
        sprintf(want, "at least %u bytes", (unsigned)header_bytes);
        CHECK(error_mentions(want)); /* exact: meta's length and tag are in */
    }
    CHECK_STATUS(open_and_decode(file, header_bytes - 1), SDV_ERR_TRUNCATED);
    CHECK_STATUS(open_and_decode(file, header_bytes), SDV_OK);
    /* One flipped bit anywhere in the header before DATA is caught by a CRC or a check. */
    for (i = 0; i + 8 < header_bytes; i++) {
        memcpy(copy, file, size);
        copy[i] ^= 0x10;
        if (open_and_decode(copy, size) >= 0) {
            fprintf(stderr, "flipped byte %u of the header was accepted\n", (unsigned)i);
            CHECK(0);
        }
    }
    /* A flipped payload byte is caught by DATA's CRC once the file is whole... */
    memcpy(copy, file, size);
    copy[header_bytes + (size - header_bytes) / 2] ^= 0x01;
    CHECK_STATUS(open_and_decode(copy, size), SDV_ERR_INVALID);
    CHECK(error_mentions("CRC"));
    /* ...and a prefix without the CRC still decodes, without crashing, to something. */
    CHECK_STATUS(open_and_decode(copy, size - 8), SDV_OK);
    /* Trailing garbage. */
    {
        uint8_t *longer = (uint8_t *)malloc(size + 3);
        if (longer != NULL) {
            memcpy(longer, file, size);
            memset(longer + size, 0xAB, 3);
            CHECK_STATUS(open_and_decode(longer, size + 3), SDV_ERR_INVALID);
            free(longer);
        }
    }
    free(copy);
}

/* Decodes the whole file at several byte budgets and pass counts. */
static void test_budgets(sdv_decoder *dec, const sdv_info *info, const sdv_volume *full) {
    size_t budgets[5];
    double errs[5];
    int k;
    uint32_t p;
    sdv_mesh *mesh = NULL;
    sdv_volume *vol = NULL;
    sdv_decode_stats stats;
    size_t payload = info->file_bytes - info->header_bytes;

    budgets[0] = info->header_bytes + payload / 16;
    budgets[1] = info->header_bytes + payload / 8;
    budgets[2] = info->header_bytes + payload / 4;
    budgets[3] = info->header_bytes + payload / 2;
    budgets[4] = info->file_bytes;
    for (k = 0; k < 5; k++) {
        CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_BYTES, budgets[k], 0, &mesh, &vol,
                                        &stats),
                     SDV_OK);
        CHECK(stats.bytes_used <= budgets[k]);
        CHECK(stats.grid.dims[0] == info->grid.dims[0]);
        CHECK(mesh_ok(mesh));
        errs[k] = rms_diff(vol, full);
        CHECK(errs[k] >= 0.0);
        CHECK(stats.complete == (k == 4));
        printf("budget %6u bytes: %6u vertices, %6u triangles, RMS %.5f of a cell %.5f\n",
               (unsigned)budgets[k], (unsigned)sdv_mesh_vertex_count(mesh),
               (unsigned)sdv_mesh_triangle_count(mesh), errs[k], info->grid.cell);
        sdv_mesh_free(mesh);
        sdv_volume_free(vol);
    }
    CHECK(errs[4] == 0.0);
    CHECK(errs[2] < errs[0]);
    CHECK(errs[3] < errs[1]);

    /* A budget that ends inside the headers, a bad kind, a level beyond the coarsest. */
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_BYTES, info->header_bytes - 1, 0, &mesh,
                                    NULL, NULL),
                 SDV_ERR_INVALID);
    CHECK(mesh == NULL);
    CHECK_STATUS(sdv_decoder_decode(dec, 9, 0, 0, &mesh, NULL, NULL), SDV_ERR_INVALID);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, info->levels + 1, &mesh, NULL,
                                    NULL),
                 SDV_ERR_INVALID);
    CHECK(error_mentions("level"));

    /* Pass budgets: each pass count is honoured, and all passes give the full volume. */
    for (p = 1; p <= info->passes; p += (info->passes + 3) / 4) {
        CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_PASSES, p, 0, NULL, NULL, &stats),
                     SDV_OK);
        CHECK(stats.passes_complete == p);
    }
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_PASSES, info->passes, 0, NULL, &vol,
                                    &stats),
                 SDV_OK);
    CHECK(rms_diff(vol, full) == 0.0);
    sdv_volume_free(vol);

    /* The coarsest level: a grid about 2^levels times coarser, still a surface. */
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 1, &mesh, &vol, &stats), SDV_OK);
    CHECK(stats.grid.cell == 2.0 * info->grid.cell);
    CHECK(stats.grid.dims[0] <= info->grid.dims[0] / 2 + 1);
    CHECK(sdv_volume_sample_count(vol) ==
          stats.grid.dims[0] * stats.grid.dims[1] * stats.grid.dims[2]);
    CHECK(mesh_ok(mesh));
    sdv_mesh_free(mesh);
    sdv_volume_free(vol);
}

/* Feeds the file one byte at a time, decoding a few times on the way. */
static void test_incremental(const uint8_t *file, size_t size, size_t header_bytes,
                             const sdv_volume *full) {
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = NULL;
    sdv_volume *vol = NULL;
    sdv_info info;
    sdv_decode_stats stats;
    size_t n, next_decode = header_bytes, decodes = 0, wrong = 0;
    double last_err = -1.0;

    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION, &dec), SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL),
                 SDV_NEED_MORE);
    CHECK(mesh == NULL);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_NEED_MORE);
    CHECK_STATUS(sdv_decoder_append(dec, NULL, 0), SDV_NEED_MORE);
    for (n = 1; n <= size; n++) {
        sdv_status st = sdv_decoder_append(dec, file + n - 1, 1);
        if (st != (n < header_bytes ? SDV_NEED_MORE : SDV_OK)) {
            wrong++;
        }
        if (n == next_decode || n == size) {
            CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, &vol, &stats),
                         SDV_OK);
            CHECK(stats.bytes_used <= n);
            if (n > header_bytes + (size - header_bytes) / 8) {
                CHECK(mesh_ok(mesh));
            }
            last_err = rms_diff(vol, full);
            sdv_mesh_free(mesh);
            sdv_volume_free(vol);
            mesh = NULL;
            vol = NULL;
            decodes++;
            next_decode += (size - header_bytes) / 5 + 1;
        }
    }
    CHECK(wrong == 0);
    CHECK(decodes >= 6);
    CHECK(last_err == 0.0);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.complete == 1);
    CHECK(info.bytes_present == size);
    CHECK(info.passes_present == info.passes);
    /* A byte past the end is refused, and the decoder stays usable. */
    CHECK_STATUS(sdv_decoder_append(dec, file, 1), SDV_ERR_INVALID);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.bytes_present == size && info.complete == 1);
    sdv_decoder_free(dec);

    /* A corrupt stream: the append that breaks the header is refused, nothing else moves. */
    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION, &dec), SDV_OK);
    CHECK_STATUS(sdv_decoder_append(dec, file, 8), SDV_NEED_MORE);
    CHECK_STATUS(sdv_decoder_append(dec, (const uint8_t *)"\xff\xff\xff\xff????", 8),
                 SDV_ERR_INVALID);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_NEED_MORE);
    CHECK(info.bytes_present == 8);
    CHECK_STATUS(sdv_decoder_append(dec, file + 8, size - 8), SDV_OK);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.complete == 1);
    sdv_decoder_free(dec);
}

static void test_volume_roundtrip(const sdv_volume *full, const char *scratch,
                                  const sdv_mesh *decoded) {
    sdv_grid grid;
    sdv_buffer *buf = NULL;
    sdv_decoder *dec = NULL;
    sdv_volume *back = NULL;
    sdv_mesh *mesh = NULL, *reread = NULL;
    size_t i, n = sdv_volume_sample_count(full), inside = 0;
    const float *s = sdv_volume_samples(full);
    char path[1024];

    CHECK_STATUS(sdv_volume_grid(full, &grid), SDV_OK);
    CHECK(n == grid.dims[0] * grid.dims[1] * grid.dims[2]);
    for (i = 0; i < n; i++) {
        inside += s[i] < 0.0f;
    }
    CHECK(inside > 0 && inside < n);
    CHECK_STATUS(sdv_volume_extract_mesh(full, 0.0f, &mesh), SDV_OK);
    CHECK(sdv_mesh_triangle_count(mesh) == sdv_mesh_triangle_count(decoded));
    sdv_mesh_free(mesh);
    mesh = NULL;

    CHECK_STATUS(sdv_encode_volume(SDV_ABI_VERSION, &grid, s, n - 1, NULL, &buf),
                 SDV_ERR_INVALID);
    CHECK_STATUS(sdv_encode_volume(SDV_ABI_VERSION, &grid, s, n, NULL, &buf), SDV_OK);
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(buf), sdv_buffer_size(buf),
                                  &dec),
                 SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, &back, NULL), SDV_OK);
    /* Coded again on the same step: close to the original. */
    CHECK(rms_diff(back, full) >= 0.0 && rms_diff(back, full) < grid.cell / 4.0);
    CHECK(mesh_ok(mesh));

    if (strlen(scratch) < sizeof path - 16) {
        sprintf(path, "%s/decoded.ply", scratch);
        CHECK_STATUS(sdv_mesh_write_file(mesh, path), SDV_OK);
        CHECK_STATUS(sdv_mesh_read_file(SDV_ABI_VERSION, path, &reread), SDV_OK);
        CHECK(sdv_mesh_triangle_count(reread) == sdv_mesh_triangle_count(mesh));
        sprintf(path, "%s/decoded.xyz", scratch);
        CHECK_STATUS(sdv_mesh_write_file(mesh, path), SDV_ERR_NOT_SUPPORTED);
    }
    sdv_mesh_free(reread);
    sdv_mesh_free(mesh);
    sdv_volume_free(back);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
}


/* Issue 22: a NaN or infinite sample is refused, naming the first. */
static void test_nonfinite_samples(void) {
    sdv_grid grid;
    float s[64];
    sdv_buffer *buf = NULL;
    int i;
    memset(&grid, 0, sizeof grid);
    grid.dims[0] = grid.dims[1] = grid.dims[2] = 4;
    grid.cell = 0.5;
    for (i = 0; i < 64; i++) {
        s[i] = (float)(i % 4) - 1.5f;
    }
    s[21] = (float)NAN;
    CHECK_STATUS(sdv_encode_volume(SDV_ABI_VERSION, &grid, s, 64, NULL, &buf),
                 SDV_ERR_INVALID);
    CHECK(buf == NULL);
    CHECK(error_mentions("samples[21] (sample (1, 1, 1))"));
    s[21] = 0.5f;
    s[63] = (float)HUGE_VAL;
    CHECK_STATUS(sdv_encode_volume(SDV_ABI_VERSION, &grid, s, 64, NULL, &buf),
                 SDV_ERR_INVALID);
    CHECK(error_mentions("samples[63]"));
    s[63] = 0.5f;
    CHECK_STATUS(sdv_encode_volume(SDV_ABI_VERSION, &grid, s, 64, NULL, &buf), SDV_OK);
    sdv_buffer_free(buf);
}

/* Issue 22: bytes_used is the shortest prefix that decodes the same: the whole file when
 * complete, and a prefix of that length decodes to the same volume. */
static void test_bytes_used(const uint8_t *file, size_t size, const sdv_info *info) {
    sdv_decoder *dec = NULL;
    sdv_volume *a = NULL, *b = NULL;
    sdv_decode_stats st, st2;
    size_t budget = info->header_bytes + (size - info->header_bytes) / 3;
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, file, size, &dec), SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, NULL, NULL, &st), SDV_OK);
    CHECK(st.complete == 1 && st.bytes_used == size);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_BYTES, budget, 0, NULL, &a, &st), SDV_OK);
    CHECK(st.complete == 0 && st.bytes_used <= budget && st.bytes_used > info->header_bytes);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_BYTES, st.bytes_used, 0, NULL, &b, &st2),
                 SDV_OK);
    CHECK(st2.bytes_used == st.bytes_used && st2.passes_complete == st.passes_complete);
    CHECK(rms_diff(a, b) == 0.0);
    sdv_volume_free(a);
    sdv_volume_free(b);
    sdv_decoder_free(dec);
}

/* Issue 22: before the header is in, the decoder says how long it is at least, and exactly
 * once the length and tag of the chunk before DATA (meta, in libsdv's files) have arrived. */
static void test_header_length(const uint8_t *file, size_t header_bytes) {
    sdv_decoder *dec = NULL;
    sdv_info info;
    size_t n, meta = 0, wrong = 0, last = 0;
    for (n = 8; n + 4 <= header_bytes; n++) {
        if (memcmp(file + n, "meta", 4) == 0) {
            meta = n - 4;
        }
    }
    CHECK(meta > 0);
    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION, &dec), SDV_OK);
    for (n = 0; n < header_bytes; n++) {
        CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_NEED_MORE);
        if (info.header_bytes <= n || info.header_bytes > header_bytes ||
            info.header_bytes < last || info.bytes_present != n ||
            (n >= meta + 8 && info.header_bytes != header_bytes)) {
            wrong++;
        }
        last = info.header_bytes;
        sdv_decoder_append(dec, file + n, 1);
    }
    CHECK(wrong == 0);
    CHECK(error_mentions("at least"));
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.header_bytes == header_bytes);
    sdv_decoder_free(dec);
}

/* What a progress callback saw. */
typedef struct progress_log {
    int calls, after_cancel, backwards, out_of_range;
    uint32_t stages; /* bit per stage seen */
    double last;
    int cancel_at_stage; /* cancel on the first call in this stage; 0 never */
    int cancelled;
} progress_log;

static int32_t on_progress(void *user, uint32_t stage, double fraction) {
    progress_log *log = (progress_log *)user;
    if (log->cancelled) {
        log->after_cancel++;
    }
    log->calls++;
    log->backwards += fraction < log->last;
    log->out_of_range += !(fraction >= 0.0 && fraction <= 1.0);
    log->last = fraction;
    if (stage < 32) {
        log->stages |= 1u << stage;
    }
    if ((int)stage == log->cancel_at_stage) {
        log->cancelled = 1;
        return 1;
    }
    return 0;
}

/* Issue 22: progress and cancellation, for encodes and decodes. */
static void test_progress(const sdv_mesh *input) {
    sdv_encode_options opts;
    sdv_buffer *buf = NULL;
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = NULL;
    sdv_volume *vol = NULL;
    progress_log log;
    const float *p = sdv_mesh_positions(input);
    const uint32_t *t = sdv_mesh_indices(input);
    size_t nv = sdv_mesh_vertex_count(input), nt = sdv_mesh_triangle_count(input);

    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    opts.resolution = 32;
    opts.progress = on_progress;
    opts.progress_user = &log;
    memset(&log, 0, sizeof log);
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_OK);
    CHECK(log.calls >= 4 && log.backwards == 0 && log.out_of_range == 0 && log.last == 1.0);
    CHECK(log.stages == ((1u << SDV_STAGE_DISTANCE) | (1u << SDV_STAGE_TRANSFORM) |
                         (1u << SDV_STAGE_CODING)));

    memset(&log, 0, sizeof log);
    log.cancel_at_stage = SDV_STAGE_TRANSFORM;
    {
        sdv_buffer *cancelled = (sdv_buffer *)1;
        CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &cancelled),
                     SDV_ERR_CANCELLED);
        CHECK(cancelled == NULL && log.cancelled == 1 && log.after_cancel == 0);
        CHECK(error_mentions("cancelled"));
    }

    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(buf), sdv_buffer_size(buf),
                                  &dec),
                 SDV_OK);
    memset(&log, 0, sizeof log);
    CHECK_STATUS(sdv_decoder_set_progress(dec, on_progress, &log), SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL), SDV_OK);
    CHECK(log.calls >= 4 && log.backwards == 0 && log.last == 1.0);
    CHECK(log.stages == ((1u << SDV_STAGE_DECODING) | (1u << SDV_STAGE_SURFACE)));
    sdv_mesh_free(mesh);
    mesh = NULL;
    memset(&log, 0, sizeof log);
    log.cancel_at_stage = SDV_STAGE_SURFACE;
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, &vol, NULL),
                 SDV_ERR_CANCELLED);
    CHECK(mesh == NULL && vol == NULL && log.after_cancel == 0);
    /* The decoder is unchanged: without the callback it decodes again. */
    CHECK_STATUS(sdv_decoder_set_progress(dec, NULL, NULL), SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL), SDV_OK);
    CHECK(mesh_ok(mesh));
    sdv_mesh_free(mesh);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
}

/* Issue 22: decode memory is known and limited before anything is decoded. */
static void test_memory_limit(const uint8_t *file, size_t size, const sdv_info *info) {
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = NULL;
    uint64_t bytes = 0;
    uint64_t samples = (uint64_t)info->grid.dims[0] * info->grid.dims[1] * info->grid.dims[2];
    CHECK_STATUS(sdv_decoder_new(SDV_ABI_VERSION, &dec), SDV_OK);
    CHECK_STATUS(sdv_decoder_memory(dec, 0, &bytes), SDV_NEED_MORE);
    CHECK_STATUS(sdv_decoder_set_memory_limit(dec, 1000), SDV_OK);
    CHECK_STATUS(sdv_decoder_append(dec, file, size), SDV_ERR_TOO_LARGE);
    CHECK(error_mentions("limit"));
    CHECK_STATUS(sdv_decoder_set_memory_limit(dec, 0), SDV_OK);
    CHECK_STATUS(sdv_decoder_append(dec, file, size), SDV_OK);
    CHECK_STATUS(sdv_decoder_memory(dec, 0, &bytes), SDV_OK);
    CHECK(bytes == 32 * samples);
    CHECK_STATUS(sdv_decoder_memory(dec, info->levels + 1, &bytes), SDV_ERR_INVALID);
    CHECK_STATUS(sdv_decoder_set_memory_limit(dec, bytes - 1), SDV_ERR_TOO_LARGE);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL),
                 SDV_ERR_TOO_LARGE);
    CHECK(mesh == NULL);
    CHECK_STATUS(sdv_decoder_set_memory_limit(dec, bytes), SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL), SDV_OK);
    sdv_mesh_free(mesh);
    sdv_decoder_free(dec);
}

/* Issue 22: decoding into the caller's buffer, sized from the level's grid. */
static void test_decode_into(sdv_decoder *dec, const sdv_info *info, const sdv_volume *full) {
    sdv_grid g;
    sdv_decode_stats st;
    sdv_volume *coarse = NULL;
    size_t n, i, same = 0;
    float *buf;
    const float *want = sdv_volume_samples(full);
    CHECK_STATUS(sdv_decoder_level_grid(dec, 0, &g), SDV_OK);
    CHECK(memcmp(&g, &info->grid, sizeof g) == 0);
    n = g.dims[0] * g.dims[1] * g.dims[2];
    buf = (float *)malloc(n * sizeof *buf);
    if (buf == NULL) {
        return;
    }
    CHECK_STATUS(sdv_decoder_decode_volume_into(dec, SDV_BUDGET_ALL, 0, 0, buf, n - 1, &st),
                 SDV_ERR_INVALID);
    CHECK(error_mentions("capacity"));
    CHECK_STATUS(sdv_decoder_decode_volume_into(dec, SDV_BUDGET_ALL, 0, 0, NULL, n, &st),
                 SDV_ERR_NULL);
    CHECK_STATUS(sdv_decoder_decode_volume_into(dec, SDV_BUDGET_ALL, 0, 0, buf, n, &st),
                 SDV_OK);
    for (i = 0; i < n; i++) {
        same += buf[i] == want[i];
    }
    CHECK(same == n && st.complete == 1);
    CHECK_STATUS(sdv_decoder_level_grid(dec, 1, &g), SDV_OK);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 1, NULL, &coarse, &st), SDV_OK);
    CHECK(memcmp(&g, &st.grid, sizeof g) == 0);
    CHECK(g.origin[0] == info->grid.origin[0] && g.cell == 2.0 * info->grid.cell);
    CHECK_STATUS(sdv_decoder_level_grid(dec, info->levels + 1, &g), SDV_ERR_INVALID);
    sdv_volume_free(coarse);
    free(buf);
}

/* Issue 22: a mesh read from memory is the mesh read from its file. */
static void test_read_memory(const char *path, const sdv_mesh *input) {
    FILE *f = fopen(path, "rb");
    long len;
    uint8_t *bytes;
    sdv_mesh *m = (sdv_mesh *)1;
    if (f == NULL) {
        CHECK(f != NULL);
        return;
    }
    fseek(f, 0, SEEK_END);
    len = ftell(f);
    fseek(f, 0, SEEK_SET);
    bytes = (uint8_t *)malloc((size_t)len);
    if (bytes == NULL || fread(bytes, 1, (size_t)len, f) != (size_t)len) {
        CHECK(0);
        fclose(f);
        free(bytes);
        return;
    }
    fclose(f);
    CHECK_STATUS(sdv_mesh_read_memory(SDV_ABI_VERSION, bytes, (size_t)len, "PLY", &m), SDV_OK);
    CHECK(sdv_mesh_vertex_count(m) == sdv_mesh_vertex_count(input));
    CHECK(sdv_mesh_triangle_count(m) == sdv_mesh_triangle_count(input));
    CHECK(memcmp(sdv_mesh_positions(m), sdv_mesh_positions(input),
                 12 * sdv_mesh_vertex_count(m)) == 0);
    sdv_mesh_free(m);
    CHECK_STATUS(sdv_mesh_read_memory(SDV_ABI_VERSION, bytes, (size_t)len, "xyz", &m),
                 SDV_ERR_NOT_SUPPORTED);
    CHECK(m == NULL);
    CHECK_STATUS(sdv_mesh_read_memory(SDV_ABI_VERSION, bytes, (size_t)len, NULL, &m),
                 SDV_ERR_NULL);
    CHECK_STATUS(sdv_mesh_read_memory(SDV_ABI_VERSION, bytes, (size_t)len / 2, "ply", &m),
                 SDV_ERR_INVALID);
    CHECK_STATUS(sdv_mesh_read_memory(SDV_ABI_VERSION, bytes, (size_t)len, "obj", &m),
                 SDV_ERR_INVALID);
    free(bytes);
}

/* Issue 22: the grid and memory of an encode, before any work. */
static void test_memory_estimate(const sdv_mesh *input) {
    double lo[3] = {1e30, 1e30, 1e30}, hi[3] = {-1e30, -1e30, -1e30};
    const float *p = sdv_mesh_positions(input);
    size_t i, nv = sdv_mesh_vertex_count(input);
    sdv_encode_options opts;
    uint64_t bytes = 0, avail = 0;
    sdv_grid g;
    for (i = 0; i < 3 * nv; i++) {
        lo[i % 3] = p[i] < lo[i % 3] ? p[i] : lo[i % 3];
        hi[i % 3] = p[i] > hi[i % 3] ? p[i] : hi[i % 3];
    }
    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    opts.resolution = 40;
    CHECK_STATUS(sdv_encode_memory_estimate(SDV_ABI_VERSION, lo, hi, &opts, &bytes, &avail, &g),
                 SDV_OK);
    CHECK(g.dims[0] <= 40 && g.dims[1] <= 40 && g.dims[2] <= 40);
    CHECK(g.dims[0] == 40 || g.dims[1] == 40 || g.dims[2] == 40);
    CHECK(bytes == 32 * (uint64_t)(g.dims[0] * g.dims[1] * g.dims[2]));
    CHECK(avail > bytes);
    /* 1200^3 samples fit the format but not this machine. */
    opts.resolution = 1200;
    CHECK_STATUS(sdv_encode_memory_estimate(SDV_ABI_VERSION, lo, hi, &opts, &bytes, &avail, &g),
                 SDV_ERR_TOO_LARGE);
    CHECK(error_mentions("MiB") && bytes > avail);
    opts.resolution = 40;
    hi[0] = lo[0] - 1.0;
    CHECK_STATUS(sdv_encode_memory_estimate(SDV_ABI_VERSION, lo, hi, &opts, NULL, NULL, NULL),
                 SDV_ERR_INVALID);
    CHECK_STATUS(sdv_encode_memory_estimate(SDV_ABI_VERSION, NULL, hi, &opts, NULL, NULL, NULL),
                 SDV_ERR_NULL);
}

/* Issue 22: quality targets, the up axis, and the 1.1 options checked. */
static void test_targets_and_up(const sdv_mesh *input) {
    sdv_encode_options opts;
    sdv_buffer *buf = NULL, *whole = NULL;
    sdv_decoder *dec = NULL;
    sdv_info info;
    const float *p = sdv_mesh_positions(input);
    const uint32_t *t = sdv_mesh_indices(input);
    size_t nv = sdv_mesh_vertex_count(input), nt = sdv_mesh_triangle_count(input);

    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    CHECK(opts.sign == SDV_SIGN_AUTO && opts.up_axis == SDV_UP_UNKNOWN);
    CHECK(opts.target_psnr == 0.0 && opts.target_error == 0.0 && opts.progress == NULL);
    opts.resolution = 32;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &whole), SDV_OK);
    opts.target_error = 0.01; /* 40 dB */
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_OK);
    CHECK(sdv_buffer_size(buf) < sdv_buffer_size(whole));
    sdv_buffer_free(buf);
    buf = NULL;
    opts.target_psnr = 40.0;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("target_psnr"));
    opts.target_error = 0.0;
    opts.max_bytes = 5000;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("max_bytes"));
    opts.max_bytes = 0;
    opts.target_psnr = 0.0;
    opts.target_error = 2.0;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    opts.target_error = 0.0;
    opts.up_axis = 7;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_ERR_INVALID);
    CHECK(error_mentions("up_axis"));
    opts.up_axis = SDV_UP_POS_Z;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, p, nv, t, nt, &opts, &buf), SDV_OK);
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(buf), sdv_buffer_size(buf),
                                  &dec),
                 SDV_OK);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.up_axis == SDV_UP_POS_Z);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
    sdv_buffer_free(whole);
}

/* Issue 22: an unsigned file (a plane, which encloses nothing) decodes to the shell at half a
 * cell, not to an empty zero set, and sdv_info says which rule the file holds. */
static void test_unsigned_sheet(void) {
    static const float plane[] = {-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0};
    static const uint32_t tris[] = {0, 1, 2, 0, 2, 3};
    sdv_encode_options opts;
    sdv_buffer *buf = NULL;
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = NULL, *zero = NULL;
    sdv_volume *vol = NULL;
    sdv_decode_stats stats;
    sdv_info info;

    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    opts.resolution = 24;
    opts.sign = SDV_SIGN_UNSIGNED;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, plane, 4, tris, 2, &opts, &buf), SDV_OK);
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(buf), sdv_buffer_size(buf),
                                  &dec),
                 SDV_OK);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.sign == SDV_SIGN_UNSIGNED);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, &vol, &stats), SDV_OK);
    CHECK(sdv_mesh_triangle_count(mesh) > 0 && mesh_ok(mesh));
    /* The same shell from the volume at half a cell; the zero set of unsigned distances is
     * empty (nothing is below 0). */
    CHECK_STATUS(sdv_volume_extract_mesh(vol, (float)(0.5 * stats.grid.cell), &zero), SDV_OK);
    CHECK(sdv_mesh_triangle_count(zero) == sdv_mesh_triangle_count(mesh));
    sdv_mesh_free(zero);
    zero = NULL;
    CHECK_STATUS(sdv_volume_extract_mesh(vol, 0.0f, &zero), SDV_OK);
    CHECK(sdv_mesh_triangle_count(zero) == 0);
    sdv_mesh_free(zero);
    sdv_mesh_free(mesh);
    sdv_volume_free(vol);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);

    /* A signed encode records its rule too. */
    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    opts.resolution = 24;
    opts.sign = SDV_SIGN_PSEUDONORMAL;
    {
        static const float tet[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
        static const uint32_t faces[] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
        CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, tet, 4, faces, 4, &opts, &buf), SDV_OK);
    }
    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(buf), sdv_buffer_size(buf),
                                  &dec),
                 SDV_OK);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.sign == SDV_SIGN_PSEUDONORMAL);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
}

/* Issue 22: a program built against ABI 1.0 has shorter structs; the library neither reads
 * nor writes past them. */
static void test_abi_1_0(const sdv_mesh *input) {
    const uint32_t v10 = SDV_ABI_VERSION & ~0xffu;
    sdv_encode_options opts;
    sdv_info info;
    sdv_buffer *buf = NULL;
    sdv_decoder *dec = NULL;
    const unsigned char *o = (const unsigned char *)&opts, *in = (const unsigned char *)&info;
    size_t i, opts_1_0 = offsetof(sdv_encode_options, up_axis);
    size_t info_1_0 = offsetof(sdv_info, up_axis), touched = 0;

    memset(&opts, 0xAB, sizeof opts); /* 1.1 fields: garbage a 1.0 caller never set */
    CHECK_STATUS(sdv_encode_options_init(v10, &opts), SDV_OK);
    for (i = opts_1_0; i < sizeof opts; i++) {
        touched += o[i] != 0xAB;
    }
    CHECK(touched == 0 && opts.resolution == 128 && opts.sign == SDV_SIGN_AUTO);
    opts.resolution = 24;
    /* The garbage progress pointer and targets are not read. */
    CHECK_STATUS(sdv_encode(v10, sdv_mesh_positions(input), sdv_mesh_vertex_count(input),
                            sdv_mesh_indices(input), sdv_mesh_triangle_count(input), &opts,
                            &buf),
                 SDV_OK);
    CHECK_STATUS(sdv_decoder_new(v10, &dec), SDV_OK);
    CHECK_STATUS(sdv_decoder_append(dec, sdv_buffer_data(buf), sdv_buffer_size(buf)), SDV_OK);
    memset(&info, 0xAB, sizeof info);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    touched = 0;
    for (i = info_1_0; i < sizeof info; i++) {
        touched += in[i] != 0xAB;
    }
    CHECK(touched == 0 && info.complete == 1);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
}

int main(int argc, char **argv) {
    sdv_mesh *input = NULL, *decoded = NULL;
    sdv_encode_options opts;
    sdv_buffer *buf = NULL;
    sdv_decoder *dec = NULL;
    sdv_volume *full = NULL;
    sdv_info info;
    const uint8_t *file;
    size_t size;

    if (argc != 3 && !(argc == 4 && strcmp(argv[3], "quick") == 0)) {
        fprintf(stderr, "usage: %s MESH SCRATCH_DIR [quick]\n", argv[0]);
        return 2;
    }
    test_versions();
    test_null_arguments();
    test_nonfinite_samples();

    CHECK_STATUS(sdv_mesh_read_file(SDV_ABI_VERSION, argv[1], &input), SDV_OK);
    if (input == NULL) {
        return 1;
    }
    printf("%s: %u vertices, %u triangles\n", argv[1],
           (unsigned)sdv_mesh_vertex_count(input), (unsigned)sdv_mesh_triangle_count(input));
    test_bad_options(input);
    test_read_memory(argv[1], input);
    test_memory_estimate(input);
    test_progress(input);
    if (argc == 3) { /* a quality target measures a dozen surfaces: seconds, minutes in valgrind */
        test_targets_and_up(input);
    }
    test_abi_1_0(input);
    test_unsigned_sheet();

    CHECK_STATUS(sdv_encode_options_init(SDV_ABI_VERSION, &opts), SDV_OK);
    CHECK(opts.resolution == 128 && opts.sign == SDV_SIGN_AUTO);
    opts.resolution = 40;
    CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, sdv_mesh_positions(input),
                            sdv_mesh_vertex_count(input), sdv_mesh_indices(input),
                            sdv_mesh_triangle_count(input), &opts, &buf),
                 SDV_OK);
    if (buf == NULL) {
        sdv_mesh_free(input);
        return 1;
    }
    file = sdv_buffer_data(buf);
    size = sdv_buffer_size(buf);
    printf("encoded at resolution 40: %u bytes\n", (unsigned)size);

    CHECK_STATUS(sdv_decoder_open(SDV_ABI_VERSION, file, size, &dec), SDV_OK);
    CHECK_STATUS(sdv_decoder_info(dec, &info), SDV_OK);
    CHECK(info.file_bytes == size && info.bytes_present == size && info.complete == 1);
    CHECK(info.header_bytes > 8 && info.header_bytes < size);
    CHECK(info.levels >= 1 && info.passes >= 4 && info.passes_present == info.passes);
    CHECK(info.grid.dims[0] <= 40 && info.grid.dims[1] <= 40 && info.grid.dims[2] <= 40);
    printf("grid %ux%ux%u, %u levels, %u passes, %u header bytes\n",
           (unsigned)info.grid.dims[0], (unsigned)info.grid.dims[1],
           (unsigned)info.grid.dims[2], info.levels, info.passes,
           (unsigned)info.header_bytes);
    CHECK_STATUS(sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &decoded, &full, NULL), SDV_OK);
    CHECK(mesh_ok(decoded));

    if (full != NULL) {
        test_budgets(dec, &info, full);
        test_incremental(file, size, info.header_bytes, full);
        test_volume_roundtrip(full, argv[2], decoded);
        test_decode_into(dec, &info, full);
    }
    test_corrupt(file, size, info.header_bytes);
    test_bytes_used(file, size, &info);
    test_header_length(file, info.header_bytes);
    test_memory_limit(file, size, &info);

    /* A size-limited file is a prefix of the full one, cut at a pass or byte. */
    {
        sdv_buffer *small = NULL;
        opts.max_bytes = info.header_bytes + (size - info.header_bytes) / 3;
        CHECK_STATUS(sdv_encode(SDV_ABI_VERSION, sdv_mesh_positions(input),
                                sdv_mesh_vertex_count(input), sdv_mesh_indices(input),
                                sdv_mesh_triangle_count(input), &opts, &small),
                     SDV_OK);
        CHECK(sdv_buffer_size(small) <= opts.max_bytes);
        CHECK_STATUS(open_and_decode(sdv_buffer_data(small), sdv_buffer_size(small)), SDV_OK);
        sdv_buffer_free(small);
    }

    sdv_volume_free(full);
    sdv_mesh_free(decoded);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
    sdv_mesh_free(input);
    printf("%d checks, %d failed\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
