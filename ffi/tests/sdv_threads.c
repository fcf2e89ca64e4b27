/* Threads and the C ABI: concurrent callers, worker threads joined before each call returns,
 * the bound on sdv_set_threads, and no leak (issue 22). Run by tests/c_api.rs under
 * valgrind --leak-check=full --errors-for-leak-kinds=definite,possible. Linux only (it counts
 * the process's threads in /proc/self/task). Usage: sdv_threads */
#include "sdv.h"

#include <dirent.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

static int failures = 0;
static int checks = 0;
static pthread_mutex_t count_lock = PTHREAD_MUTEX_INITIALIZER;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        pthread_mutex_lock(&count_lock);                                               \
        checks++;                                                                      \
        if (!(cond)) {                                                                 \
            failures++;                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s (last error: %s)\n", __FILE__,    \
                    __LINE__, #cond, sdv_last_error());                                \
        }                                                                              \
        pthread_mutex_unlock(&count_lock);                                             \
    } while (0)

/* Threads of this process now. */
static int threads_alive(void) {
    DIR *d = opendir("/proc/self/task");
    struct dirent *e;
    int n = 0;
    if (d == NULL) {
        return -1;
    }
    while ((e = readdir(d)) != NULL) {
        n += e->d_name[0] != '.';
    }
    closedir(d);
    return n;
}

/* A unit cube: 8 vertices, 12 triangles, counter-clockwise from outside. */
static const float cube_p[24] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0,
                                 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
static const uint32_t cube_t[36] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                    2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 3, 0, 4, 3, 4, 7};

/* Encodes the cube at `resolution` and decodes it; 1 on success. */
static int encode_decode(uint32_t resolution) {
    sdv_encode_options opts;
    sdv_buffer *buf = NULL;
    sdv_decoder *dec = NULL;
    sdv_mesh *mesh = NULL;
    int ok = sdv_encode_options_init(SDV_ABI_VERSION, &opts) == SDV_OK;
    opts.resolution = resolution;
    ok = ok && sdv_encode(SDV_ABI_VERSION, cube_p, 8, cube_t, 12, &opts, &buf) == SDV_OK;
    ok = ok && sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(buf), sdv_buffer_size(buf),
                                &dec) == SDV_OK;
    ok = ok && sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, NULL) == SDV_OK;
    ok = ok && sdv_mesh_triangle_count(mesh) > 0;
    sdv_mesh_free(mesh);
    sdv_decoder_free(dec);
    sdv_buffer_free(buf);
    return ok;
}

static void *worker(void *arg) {
    (void)arg;
    CHECK(encode_decode(48));
    return NULL;
}

int main(void) {
    pthread_t t[4];
    int i, alone = threads_alive();

    CHECK(alone == 1);
    /* Each call joins its workers before it returns. */
    sdv_set_threads(4);
    CHECK(encode_decode(48));
    CHECK(threads_alive() == alone);
    sdv_set_threads(2);
    CHECK(encode_decode(32));
    CHECK(threads_alive() == alone);

#if SDV_ABI_VERSION >= 0x0101
    /* The bound: beyond SDV_MAX_THREADS is refused, and a count is capped at the cores. */
    CHECK(sdv_set_threads(100000) == SDV_ERR_INVALID);
    CHECK(strstr(sdv_last_error(), "SDV_MAX_THREADS") != NULL);
    CHECK(sdv_get_threads() == 2);
    CHECK(sdv_set_threads(SDV_MAX_THREADS) == SDV_OK);
    CHECK(sdv_get_threads() >= 1 && sdv_get_threads() <= SDV_MAX_THREADS);
    CHECK(encode_decode(24));
    CHECK(threads_alive() == alone);
    CHECK(sdv_set_threads(0) == SDV_OK && sdv_get_threads() == 1);
    CHECK(sdv_set_threads(2) == SDV_OK);
#else
    sdv_set_threads(2);
#endif

    /* Four callers at once, each call with two workers, then with one; none leaks
     * (valgrind), and every worker is gone when the callers are. */
    for (i = 0; i < 4; i++) {
        CHECK(pthread_create(&t[i], NULL, worker, NULL) == 0);
    }
    for (i = 0; i < 4; i++) {
        pthread_join(t[i], NULL);
    }
    CHECK(threads_alive() == alone);
    sdv_set_threads(1);
    for (i = 0; i < 4; i++) {
        CHECK(pthread_create(&t[i], NULL, worker, NULL) == 0);
    }
    for (i = 0; i < 4; i++) {
        pthread_join(t[i], NULL);
    }
    CHECK(threads_alive() == alone);
    printf("%d checks, %d failed\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
