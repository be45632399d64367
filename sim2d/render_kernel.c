/* The camera's raster work for one frame (sim2d/render.py, Camera.render), in one pass.

   The same arithmetic as the numpy path of Camera.render, in the same precision and order, so the
   images are the same bit for bit (tests/test_render_pin.py): float32 raster coordinates truncated
   towards zero, the obstacle heights' row search in float64. Build with -ffp-contract=off (no fused
   multiply-add: numpy rounds the product before the sum). It does less work than the numpy path:
   each column's ray stops at its first obstacle instead of gathering all its samples first. */

#include <stdint.h>
#include <string.h>

/* First index i with a[i] >= v in an increasing a[0..n) (numpy's searchsorted, side "left"). */
static long search_left(const double *a, long n, double v) {
    long lo = 0, hi = n;
    while (lo < hi) {
        long mid = lo + (hi - lo) / 2;
        if (a[mid] < v) lo = mid + 1; else hi = mid;
    }
    return lo;
}

static inline long cell(float cx, float cy, float d, float cos_a, float sin_a, long wrap, long shift) {
    float fy = cy + d * sin_a, fx = cx + d * cos_a;
    return (long)((((int32_t)fy & wrap) << shift) | ((int32_t)fx & wrap));
}

void render_frame(
    const uint8_t *code, const uint16_t *obstacle, long wrap, long shift,  /* the window's two layers */
    const uint32_t *lut,                                                    /* code -> packed RGBA */
    const float *distances, long n_ground, long n_ray,  /* ground rows' distances, then ray samples' */
    const float *cos_a, const float *sin_a, long width, float cx, float cy,  /* per column, in cells */
    const uint32_t *sky, long height, long first_ground_row,               /* the packed sky image */
    const double *neg_tan, double camera_height,                            /* per row: -tan(elevation) */
    const double *ob_heights,                               /* (obstacles + 1, 3): top, split, bottom */
    const uint32_t *ob_colours, long fog_levels,            /* (obstacles + 1, 2, fog_levels) packed */
    const int32_t *ray_fog,                                 /* per ray sample: its fog level */
    uint32_t *img,                                          /* (height, width) workspace */
    uint8_t *out)                                           /* (height, width, 3) RGB */
{
    memcpy(img, sky, sizeof(uint32_t) * height * width);
    for (long r = 0; r < n_ground; r++) {  /* every pixel of a row sees the ground at one distance */
        uint32_t *row = img + (first_ground_row + r) * width;
        float d = distances[r];
        for (long c = 0; c < width; c++)
            row[c] = lut[code[cell(cx, cy, d, cos_a[c], sin_a[c], wrap, shift)]];
    }
    for (long c = 0; c < width; c++) {  /* the first obstacle along the column's ray */
        long first = 0, k = 0;
        for (long s = 0; s < n_ray; s++) {
            uint16_t id = obstacle[cell(cx, cy, distances[n_ground + s], cos_a[c], sin_a[c], wrap, shift)];
            if (id > 0) { first = s; k = id; break; }
        }
        double dist = (double)distances[n_ground + first];
        long rows[3];
        for (int j = 0; j < 3; j++)
            rows[j] = search_left(neg_tan, height, (camera_height - ob_heights[3 * k + j]) / dist);
        long top = rows[0], bottom = rows[2];
        long split = rows[1] > top ? rows[1] : top;
        split = split < bottom ? split : bottom;
        const uint32_t *colour = ob_colours + 2 * fog_levels * k + ray_fog[first];
        for (long r = top; r < split; r++) img[r * width + c] = colour[0];          /* above the split */
        for (long r = split; r < bottom; r++) img[r * width + c] = colour[fog_levels];  /* below it */
    }
    for (long i = 0; i < height * width; i++) {  /* packed RGBA in memory order -> RGB */
        const uint8_t *px = (const uint8_t *)(img + i);
        out[3 * i] = px[0], out[3 * i + 1] = px[1], out[3 * i + 2] = px[2];
    }
}
