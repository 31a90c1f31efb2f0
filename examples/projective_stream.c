/* projective_stream.c - recursive projective reconstruction (paper 001,
 * section 4), one frame at a time, as a robot receives them.
 *
 * A scene of section 5.2 (15 points, cameras whose rotation and intrinsics
 * vary slowly, 0.5 px of noise) is drawn with subsfm_proj_scene_generate;
 * its frames are fed into a stream whose whole state lives in one buffer
 * the caller allocates. After each frame the program prints sigma-hat (the
 * back-projection error estimate (41), pixels) and the proximity measure
 * sigma_5(T) (29). It then shows the two errors a stream user must handle:
 *   SUBSFM_ERR_STREAM_FULL  the buffer holds `capacity` frames: start a new
 *                           stream (or size the buffer for more frames);
 *   SUBSFM_ERR_BAD_STATE    the buffer was never initialised, or has been
 *                           overwritten: re-initialise it.
 * A failed call leaves the state as it was, so the stream stays usable. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"

#define N 15        /* points tracked in every frame */
#define FRAMES 13   /* frames the camera delivers */
#define CAPACITY 12 /* frames the stream buffer can hold */

int main(void)
{
    static double u[FRAMES * N * 2]; /* u[frame][point][2] pixels */
    double proximity[CAPACITY - 1], sigma_hat[CAPACITY - 1];
    subsfm_proj_scene_options so;
    subsfm_proj_stream_options o;
    subsfm_proj_info info;
    size_t bytes = 0;
    void *state, *stranger;
    int st, f, held = 0;

    /* ---- a scene: FRAMES images of N points (section 5.2 set-up) ---- */
    subsfm_proj_scene_options_init(&so);
    so.n = N;
    so.m = FRAMES;
    so.slowly_varying = 1;
    so.noise_px = 0.5;
    so.seed = 6;
    st = subsfm_proj_scene_generate(u, NULL, NULL, &so);
    if (st != SUBSFM_OK) { printf("scene: %s\n", subsfm_status_string(st)); return 1; }

    /* ---- the stream: size query, one caller buffer, init ---- */
    st = subsfm_proj_stream_state_size(&bytes, N, CAPACITY);
    if (st != SUBSFM_OK) { printf("state size: %s\n", subsfm_status_string(st)); return 1; }
    state = malloc(bytes); /* malloc is aligned to SUBSFM_WORKSPACE_ALIGNMENT */
    if (state == NULL) return 1;
    subsfm_proj_stream_options_init(&o); /* window 10, one step per frame */
    st = subsfm_proj_stream_init(state, bytes, N, CAPACITY, &o);
    if (st != SUBSFM_OK) { printf("init: %s\n", subsfm_status_string(st)); free(state); return 1; }
    printf("stream of %d points, capacity %d frames, window %d: state buffer %zu bytes\n\n", N,
           CAPACITY, o.window, bytes);

    /* ---- feed the frames one by one ---- */
    printf("frame  sigma-hat (px)  proximity sigma_5(T)  sigma_5/sigma_4\n");
    for (f = 0; f < FRAMES; ++f) {
        st = subsfm_proj_stream_add_frame(state, u + (size_t)f * N * 2, N);
        if (st == SUBSFM_ERR_STREAM_FULL) {
            /* The frame was not added and the state is unchanged: a robot
             * would read the result and start a new stream here. */
            printf("frame %d: %s - the stream keeps its %d frames\n", f,
                   subsfm_status_string(st), CAPACITY);
            break;
        }
        if (st != SUBSFM_OK) { printf("add_frame %d: %s\n", f, subsfm_status_string(st)); break; }
        if (f == 0) { printf("  %2d   (first frame: stored only)\n", f); continue; }
        info.struct_size = sizeof info;
        st = subsfm_proj_stream_result(NULL, NULL, NULL, &info, state);
        if (st != SUBSFM_OK) { printf("result: %s\n", subsfm_status_string(st)); break; }
        /* sigma-hat is 0 while (41) has no degrees of freedom (2 frames) */
        printf("  %2d   %10.4f      %12.4g          %8.4f\n", f, info.sigma_hat, info.proximity,
               info.proximity_ratio);
    }
    st = subsfm_proj_stream_frames(&held, state);
    if (st != SUBSFM_OK) { printf("frames: %s\n", subsfm_status_string(st)); free(state); return 1; }

    /* The same figures, recorded by the stream after each frame (Figs. 2, 4). */
    st = subsfm_proj_stream_history(proximity, sigma_hat, state);
    if (st != SUBSFM_OK) { printf("history: %s\n", subsfm_status_string(st)); free(state); return 1; }
    printf("\n%d frames held; history after the last frame: sigma-hat %.4f px, proximity %.4g\n",
           held, sigma_hat[held - 2], proximity[held - 2]);

    /* ---- BAD_STATE: a buffer this library did not initialise ---- */
    stranger = malloc(bytes);
    if (stranger == NULL) { free(state); return 1; }
    memset(stranger, 0, bytes);
    st = subsfm_proj_stream_add_frame(stranger, u, N);
    printf("\nadd_frame on a zeroed buffer: %s\n", subsfm_status_string(st));
    if (st != SUBSFM_ERR_BAD_STATE) { free(stranger); free(state); return 1; }

    /* A stream state holds no pointers: a copy is a working stream. Its
     * header (magic, sizes, checksum; at the start of the buffer) is
     * checked on every call: overwriting it makes the buffer a foreign one.
     * (The frame data after the header is not checksummed.) */
    memcpy(stranger, state, bytes);
    st = subsfm_proj_stream_frames(&held, stranger);
    printf("copy of the state: %s, %d frames\n", subsfm_status_string(st), held);
    ((unsigned char *)stranger)[0] ^= 0x5a;
    st = subsfm_proj_stream_result(NULL, NULL, NULL, &info, stranger);
    printf("copy with its first byte overwritten: %s (re-initialise it)\n", subsfm_status_string(st));
    free(stranger);
    if (st != SUBSFM_ERR_BAD_STATE) { free(state); return 1; }

    free(state);
    return 0;
}
