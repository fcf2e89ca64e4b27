/* Progressive loading: encode a mesh, then feed the file to an incremental decoder in chunks,
 * as if it arrived over a network, and write the surface after every quarter of the file.
 * Usage: progressive IN_MESH OUT_DIR [CHUNK_BYTES] */
#include <sdv.h>
#include <stdio.h>
#include <stdlib.h>

static int fail(const char *what) {
    fprintf(stderr, "progressive: %s: %s\n", what, sdv_last_error());
    return 1;
}

int main(int argc, char **argv) {
    sdv_mesh *in = NULL;
    sdv_buffer *file = NULL;
    sdv_decoder *dec = NULL;
    sdv_encode_options opts;
    size_t chunk = argc > 3 ? (size_t)strtoul(argv[3], NULL, 10) : 512, sent = 0, size;
    size_t next_quarter;
    const uint8_t *bytes;
    int quarter = 1, status = 0;

    if (argc < 3 || chunk == 0) {
        fprintf(stderr, "usage: progressive IN_MESH OUT_DIR [CHUNK_BYTES]\n");
        return 2;
    }
    if (sdv_mesh_read_file(SDV_ABI_VERSION, argv[1], &in) != SDV_OK) {
        return fail(argv[1]);
    }
    sdv_encode_options_init(SDV_ABI_VERSION, &opts);
    opts.resolution = 64;
    if (sdv_encode(SDV_ABI_VERSION, sdv_mesh_positions(in), sdv_mesh_vertex_count(in),
                   sdv_mesh_indices(in), sdv_mesh_triangle_count(in), &opts, &file) != SDV_OK) {
        sdv_mesh_free(in);
        return fail("encode");
    }
    bytes = sdv_buffer_data(file);
    size = sdv_buffer_size(file);
    next_quarter = size / 4;
    sdv_decoder_new(SDV_ABI_VERSION, &dec);
    while (sent < size && status == 0) {
        size_t n = size - sent < chunk ? size - sent : chunk;
        sdv_status st = sdv_decoder_append(dec, bytes + sent, n);
        sent += n;
        if (st < 0) {
            status = fail("append");
        } else if (st == SDV_OK && sent >= next_quarter) {
            sdv_mesh *mesh = NULL;
            sdv_decode_stats stats;
            char path[4096];
            if (sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &mesh, NULL, &stats) != SDV_OK) {
                status = fail("decode");
                break;
            }
            snprintf(path, sizeof path, "%s/progress_%d.ply", argv[2], quarter);
            printf("%6u of %u bytes: %6u triangles -> %s\n", (unsigned)sent, (unsigned)size,
                   (unsigned)sdv_mesh_triangle_count(mesh), path);
            if (sdv_mesh_write_file(mesh, path) != SDV_OK) {
                status = fail(path);
            }
            sdv_mesh_free(mesh);
            quarter++;
            next_quarter = size / 4 * (size_t)quarter;
        }
    }
    sdv_decoder_free(dec);
    sdv_buffer_free(file);
    sdv_mesh_free(in);
    return status;
}
