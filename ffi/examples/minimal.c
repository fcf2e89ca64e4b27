/* Encode a mesh, keep the first half of the file, decode that (the README's program). */
#include <sdv.h>
#include <stdio.h>

int main(int argc, char **argv) {
    sdv_mesh *in = NULL, *out = NULL;
    sdv_buffer *file = NULL;
    sdv_decoder *dec = NULL;
    sdv_encode_options opts;
    int ok = argc == 3 && sdv_mesh_read_file(SDV_ABI_VERSION, argv[1], &in) == SDV_OK &&
             sdv_encode_options_init(SDV_ABI_VERSION, &opts) == SDV_OK;
    opts.resolution = 64;
    ok = ok && sdv_encode(SDV_ABI_VERSION, sdv_mesh_positions(in), sdv_mesh_vertex_count(in),
                          sdv_mesh_indices(in), sdv_mesh_triangle_count(in), &opts,
                          &file) == SDV_OK;
    ok = ok && sdv_decoder_open(SDV_ABI_VERSION, sdv_buffer_data(file),
                                sdv_buffer_size(file) / 2, &dec) == SDV_OK;
    ok = ok && sdv_decoder_decode(dec, SDV_BUDGET_ALL, 0, 0, &out, NULL, NULL) == SDV_OK;
    ok = ok && sdv_mesh_write_file(out, argv[2]) == SDV_OK;
    if (ok) printf("%u triangles\n", (unsigned)sdv_mesh_triangle_count(out));
    else fprintf(stderr, "usage: minimal IN_MESH OUT.ply (%s)\n", sdv_last_error());
    sdv_mesh_free(out); sdv_decoder_free(dec); sdv_buffer_free(file); sdv_mesh_free(in);
    return ok ? 0 : 1;
}
