/* The streaming measurement of issue 23, written from sdv.h alone.
 *
 * Reads FILE, pushes it into an incremental decoder (sdv_decoder_new + sdv_decoder_append) in
 * PIECE-byte pieces (default 1024) and, at every tenth of the file, decodes everything present
 * at full resolution to a mesh (SDV_BUDGET_ALL, level 0): ten decodes, the last on the whole
 * file. Then one sdv_decoder_open + decode of the whole file. Prints both wall times, their
 * ratio, the same in CPU time (clock(): every thread of the process, so on a shared machine
 * it leaves out the time other processes take), the peak RSS and the decoder's
 * working-memory estimate.
 *
 * Usage: stream FILE [PIECE] [THREADS]      (bench/stream.sh builds and runs it)
 */
#include "sdv.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static long peak_rss_kb(void) {
    struct rusage u;
    getrusage(RUSAGE_SELF, &u);
    return u.ru_maxrss;
}

static void die(const char *what, sdv_status s) {
    fprintf(stderr, "%s: %s: %s\n", what, sdv_status_name(s), sdv_last_error());
    exit(1);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s FILE [PIECE] [THREADS]\n", argv[0]);
        return 2;
    }
    size_t piece = argc > 2 ? (size_t)strtoul(argv[2], NULL, 10) : 1024;
    /* The library's default is one worker thread; a viewer would ask for the cores. */
    unsigned threads = argc > 3 ? (unsigned)strtoul(argv[3], NULL, 10) : 1;
    if (sdv_set_threads(threads) != SDV_OK) {
        fprintf(stderr, "sdv_set_threads(%u): %s\n", threads, sdv_last_error());
        return 1;
    }
    if (piece == 0) piece = 1024;
    FILE *f = fopen(argv[1], "rb");
    if (!f) { perror(argv[1]); return 1; }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *bytes = malloc((size_t)n);
    if (!bytes || fread(bytes, 1, (size_t)n, f) != (size_t)n) { perror("read"); return 1; }
    fclose(f);
    size_t size = (size_t)n;

    /* Streamed: 1 KB pieces, a decode at every tenth. */
    struct sdv_decoder *dec = NULL;
    sdv_status s = sdv_decoder_new(SDV_ABI_VERSION, &dec);
    if (s != SDV_OK) die("sdv_decoder_new", s);
    clock_t c0 = clock();
    double t0 = now(), t_decode = 0.0;
    size_t have = 0;
    int next = 1;
    size_t tris_last = 0;
    while (have < size) {
        size_t k = size - have < piece ? size - have : piece;
        s = sdv_decoder_append(dec, bytes + have, k);
        if (s < 0) die("sdv_decoder_append", s);
        have += k;
        while (next <= 10 && have >= size * (size_t)next / 10) {
            struct sdv_mesh *mesh = NULL;
            struct sdv_decode_stats st;
            double d0 = now();
            s = sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, &st);
            t_decode += now() - d0;
            if (s == SDV_NEED_MORE) { next++; continue; }
            if (s != SDV_OK) die("sdv_decoder_decode", s);
            tris_last = sdv_mesh_triangle_count(mesh);
            printf("  %3d%%  %7zu bytes  %8zu triangles  %.3f s\n", next * 10, have, tris_last,
                   now() - d0);
            sdv_mesh_free(mesh);
            next++;
        }
    }
    double t_stream = now() - t0;
    double c_stream = (double)(clock() - c0) / CLOCKS_PER_SEC;
    uint64_t held = 0;
    sdv_decoder_memory(dec, 0, &held);
    sdv_decoder_free(dec);
    long rss_stream = peak_rss_kb();

    /* One open and decode of the whole file. */
    clock_t c1 = clock();
    double t1 = now();
    s = sdv_decoder_open(SDV_ABI_VERSION, bytes, size, &dec);
    if (s != SDV_OK) die("sdv_decoder_open", s);
    struct sdv_mesh *mesh = NULL;
    s = sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL);
    if (s != SDV_OK) die("sdv_decoder_decode", s);
    double t_once = now() - t1;
    double c_once = (double)(clock() - c1) / CLOCKS_PER_SEC;
    size_t tris_once = sdv_mesh_triangle_count(mesh);
    sdv_mesh_free(mesh);
    sdv_decoder_free(dec);

    printf("file %s: %zu bytes in %zu-byte pieces, %u thread(s)\n", argv[1], size, piece, threads);
    printf("streamed: %.3f s (%.3f s in the 10 decodes), last mesh %zu triangles\n", t_stream,
           t_decode, tris_last);
    printf("one open+decode: %.3f s, %zu triangles%s\n", t_once, tris_once,
           tris_once == tris_last ? " (same as the last streamed)" : " (DIFFERS)");
    printf("ratio: %.2fx\n", t_stream / t_once);
    printf("CPU time: streamed %.3f s, one open+decode %.3f s: %.2fx\n", c_stream, c_once,
           c_stream / c_once);
    printf("peak RSS after streaming: %ld KB; decode working memory (sdv_decoder_memory): %llu KB\n",
           rss_stream, (unsigned long long)(held >> 10));
    return tris_once == tris_last ? 0 : 1;
}
