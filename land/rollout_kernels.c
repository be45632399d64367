/* The planner's LSTM rollout (land/planner.py: FastRollout), fused.
 *
 * PyTorch runs each elementwise op as its own pass over memory: an LSTM cell is six passes over the
 * gates, and at these sizes its eager sigmoid/tanh cost nearly as much as the matmul that feeds it.
 * Two ways to fuse, between which the planner chooses by timing them on the machine it runs on:
 * stage by stage (embed_actions, lstm_step: the action embedding is one pass, and each LSTM step, the
 * cell update and then the output head on its h, another; the gate matmuls stay with PyTorch's MKL),
 * or the whole rollout, gate matmuls included, in one call (lstm_rollout, at the end). Built and
 * loaded by land/kernels.py; where it cannot be built, the planner runs the same arithmetic in
 * PyTorch ops.
 *
 * The stage kernels' layouts:
 * Layouts (row-major float32; "rows" are sampled action sequences, a chunk of N):
 *   inputs  (H + 1, rows, width = E + hidden + 1): row k is [x_k | h_(k-1) | 1], the input of step k's
 *           matmul with [W_ih; W_hh; b]
 *   gates   (rows, 4 hidden), ordered (i, f, o | g)
 *   c       (rows, hidden)
 * OpenMP splits the rows. Loaded after PyTorch, the library's libgomp.so.1 is PyTorch's own, so these
 * are PyTorch's threads (torch.set_num_threads applies).
 */

#define INLINE static inline __attribute__((always_inline))

/* tanh(x) = num / den, a [13/6] rational function of x clamped where float tanh is +-1: the
 * approximation of Eigen's generic_fast_tanh_float (max error a few float ulps). No libm call, so it
 * vectorises (on AVX2, gcc only with -fno-trapping-math: land/kernels.py); kept as a fraction, so
 * that the cell below needs two divisions, not one per function. */
INLINE void tanh_fraction(float x, float *num, float *den) {
  const float bound = 7.90531110763549805f;
  x = x > bound ? bound : (x < -bound ? -bound : x);
  const float x2 = x * x;
  float p = -2.76076847742355e-16f;
  p = p * x2 + 2.00018790482477e-13f;
  p = p * x2 - 8.60467152213735e-11f;
  p = p * x2 + 5.12229709037114e-08f;
  p = p * x2 + 1.48572235717979e-05f;
  p = p * x2 + 6.37261928875436e-04f;
  p = p * x2 + 4.89352455891786e-03f;
  float q = 1.19825839466702e-06f;
  q = q * x2 + 1.18534705686654e-04f;
  q = q * x2 + 2.26843463243900e-03f;
  q = q * x2 + 4.89352518554385e-03f;
  *num = x * p;
  *den = q;  /* in [4.9e-3, 0.9]: products of three stay far from float under/overflow */
}

/* sigmoid(x) = (1 + tanh(x / 2)) / 2 = num / den */
INLINE void sigmoid_fraction(float x, float *num, float *den) {
  float p, q;
  tanh_fraction(0.5f * x, &p, &q);
  *num = q + p;
  *den = 2.0f * q;
}

INLINE float relu(float x) { return x > 0.0f ? x : 0.0f; }

/* The action embedding Dense(1 -> E) ReLU Dense(E -> E) ReLU, written into x_k of every inputs row:
 * x = ReLU(w2t^T ReLU(a w1 + b1) + b2) for each scaled action a. actions: (H, rows), step-major, row
 * stride action_stride; w1, b1, b2: (E); w2t: (E, E) as (in, out). Four rows at a time, for four
 * independent accumulator chains; E <= MAX_EMBEDDING (fixed-size accumulators, as in the head below). */
#define EMBED_ROWS 4
#define MAX_EMBEDDING 64
/* EMBED_ROWS rows from row r of actions (n of them real) into x[l * width ...] */
INLINE void embed_rows(const float *restrict actions, long r, long n, float *restrict x, long width, long e,
                       const float *restrict w1, const float *restrict b1, const float *restrict w2t,
                       const float *restrict b2) {
  float a[EMBED_ROWS], acc[EMBED_ROWS][MAX_EMBEDDING];
  for (long l = 0; l < EMBED_ROWS; l++) {
    a[l] = actions[r + (l < n ? l : 0)];
#pragma omp simd
    for (long j = 0; j < e; j++) acc[l][j] = b2[j];
  }
  for (long i = 0; i < e; i++)
    for (long l = 0; l < EMBED_ROWS; l++) {
      const float hidden = relu(a[l] * w1[i] + b1[i]);
#pragma omp simd
      for (long j = 0; j < e; j++) acc[l][j] += hidden * w2t[i * e + j];
    }
  for (long l = 0; l < n; l++)
#pragma omp simd
    for (long j = 0; j < e; j++) x[l * width + j] = relu(acc[l][j]);
}

void embed_actions(const float *restrict actions, long action_stride, float *restrict inputs, long horizon,
                   long rows, long width, long e, const float *restrict w1, const float *restrict b1,
                   const float *restrict w2t, const float *restrict b2) {
  const long blocks = (rows + EMBED_ROWS - 1) / EMBED_ROWS;
#pragma omp parallel for collapse(2) schedule(static)
  for (long k = 0; k < horizon; k++)
    for (long b = 0; b < blocks; b++) {
      const long r = b * EMBED_ROWS, n = rows - r < EMBED_ROWS ? rows - r : EMBED_ROWS;
      embed_rows(actions + k * action_stride, r, n, inputs + (k * rows + r) * width, width, e, w1, b1, w2t, b2);
    }
}

/* The output head Dense(hidden -> mid) ReLU Dense(mid -> 1) for up to ROWS rows h[0..n), as
 * logit = w2 . ReLU(w1t^T h + b1) + b2 with w1t: (hidden, mid). ROWS rows at once keep ROWS
 * independent accumulator chains in flight (one row alone waits on each FMA's latency), as many as
 * the vector registers hold: at mid = 32, 8 rows take half of AVX-512's 32 zmm registers, but all
 * of AVX2's 16 ymm (spilled), where 3 leave room for the weights (timed with -march=haswell: the
 * head 15-25% faster than with 8 rows; SSE2 alone best with 2). The accumulators have a fixed size
 * (a variable-length array defeats the vectoriser): mid <= MAX_MID, which land/kernels.py checks. */
#if defined(__AVX512F__)
#define ROWS 8
#elif defined(__AVX__) || defined(__aarch64__)
#define ROWS 3
#else
#define ROWS 2
#endif
#define MAX_MID 64
INLINE void head_rows(const float *const *h, long n, float *logits, long hidden, long mid,
                      const float *restrict w1t, const float *restrict b1, const float *restrict w2, float b2) {
  float acc[ROWS][MAX_MID];
  for (long l = 0; l < ROWS; l++)
#pragma omp simd
    for (long j = 0; j < mid; j++) acc[l][j] = b1[j];
  for (long i = 0; i < hidden; i++)
    for (long l = 0; l < ROWS; l++) {
      const float x = h[l][i];
#pragma omp simd
      for (long j = 0; j < mid; j++) acc[l][j] += x * w1t[i * mid + j];
    }
  for (long l = 0; l < n; l++) {
    float logit = b2;
#pragma omp simd reduction(+ : logit)
    for (long j = 0; j < mid; j++) logit += relu(acc[l][j]) * w2[j];
    logits[l] = logit;
  }
}

/* One LSTM step from its gate pre-activations, then the output head on its h:
 *   c = sigmoid(f) c_prev + sigmoid(i) tanh(g);   h = sigmoid(o) tanh(c);
 *   logit = w2 . ReLU(w1t^T h + b1) + b2,
 * ROWS rows at a time, so the head reads h while it is still in L1. c_prev is read with row stride
 * c_prev_stride (0: one initial state for every row; c_prev may be c); h is written to h_out with row
 * stride h_stride (into the next step's inputs rows); logits (rows) for this step, or NULL to leave
 * the head to the caller; w1t: (hidden, mid); w2: (mid); b2: (1). */
void lstm_step(const float *restrict gates, const float *c_prev, long c_prev_stride, float *c,
               float *restrict h_out, long h_stride, long rows, long hidden, float *restrict logits, long mid,
               const float *restrict w1t, const float *restrict b1, const float *restrict w2,
               const float *restrict b2) {
  const long blocks = (rows + ROWS - 1) / ROWS;
#pragma omp parallel for schedule(static)
  for (long b = 0; b < blocks; b++) {
    const long r0 = b * ROWS, n = rows - r0 < ROWS ? rows - r0 : ROWS;
    const float *hs[ROWS];
    for (long l = 0; l < ROWS; l++) {
      const long r = r0 + (l < n ? l : 0);  /* past the last row: repeat the first (its head is unused) */
      const float *g = gates + r * 4 * hidden, *cp = c_prev + r * c_prev_stride;
      float *cr = c + r * hidden, *hr = h_out + r * h_stride;
      hs[l] = hr;
      if (l >= n) continue;
#pragma omp simd
      for (long j = 0; j < hidden; j++) {
        float ni, di, nf, df, no, dn, ng, dg, nt, dt;  /* each function as numerator / denominator */
        sigmoid_fraction(g[j], &ni, &di);
        sigmoid_fraction(g[hidden + j], &nf, &df);
        sigmoid_fraction(g[2 * hidden + j], &no, &dn);
        tanh_fraction(g[3 * hidden + j], &ng, &dg);
        /* c = nf/df c_prev + ni/di ng/dg over one common denominator */
        const float cn = (nf * cp[j] * di * dg + ni * ng * df) / (df * di * dg);
        tanh_fraction(cn, &nt, &dt);
        cr[j] = cn;
        hr[j] = no * nt / (dn * dt);
      }
    }
    if (logits == 0) continue;
    if (hidden == 64 && mid == 32)
      head_rows(hs, n, logits + r0, 64, 32, w1t, b1, w2, b2[0]);
    else
      head_rows(hs, n, logits + r0, hidden, mid, w1t, b1, w2, b2[0]);
  }
}

/* The whole rollout in one pass over the rows: per block of BLOCK rows, on one thread, each step's
 * action embedding, gate matmul, cell and head, all in that thread's own cache (the stage-by-stage
 * path above hands every stage's output on to the other core's cache, and makes 2 H + 1 calls from
 * Python per chunk).
 *
 * The gate weights come packed in panels of LANES hidden units (land/planner.py: FastRollout): panel
 * u is (e + hidden, 4 LANES), its rows [W_ih; W_hh], its columns the gates (i, f, o, g) of units
 * u LANES ... (u + 1) LANES - 1; hidden is padded to a multiple of LANES with zero weights (a padded
 * unit keeps c = h = 0, and the head never reads it). A panel's sums for GROUP rows are 4 GROUP
 * vector accumulators that stay in registers while the rows' inputs are broadcast: AVX-512 has 32
 * zmm, 6 rows take 24; AVX2 has 16 ymm, 3 rows take 12 (single-threaded rollout, N = 8192, built
 * with -march=haswell: 20.5 ms, against 21.9 with 2 rows and 24.0 with 4, which spill). The cell
 * runs on the accumulators at once: the gates never go to memory.
 * Or by halves (lstm_rollout's by_halves): the panel's first two gates and then its last two, each
 * for 2 GROUP rows, into a buffer the cell then reads. Each FMA then loads a quarter of a panel
 * row instead of a whole one per row group: the same FMAs with two vector loads of the panel, not
 * four, for every row broadcast. Where the core loads fewer vectors a cycle than it does FMAs
 * (Zen 3: two 256-bit loads and two FMAs a cycle; the panel's loads were 12 of 15 per 12 FMAs) this
 * feeds the FMAs; elsewhere the buffer may cost more than it saves, so the planner times both
 * (land/rollout.py: choose). Every gate's sum runs in the same order either way: the same bits.
 * Every row starts from the same (h0, c0), so the first step's recurrent product is one vector, not
 * one per row: the caller passes bias0 = b + h0 W_hh, packed, and the first step sums over x alone. */
#if defined(__AVX512F__)
#define LANES 16
#define GROUP 6
#elif defined(__AVX__) || defined(__aarch64__)
#define LANES 8
#define GROUP 3
#else
#define LANES 4
#define GROUP 3
#endif
#define BLOCK 48  /* rows a thread takes at a time: a multiple of 2 GROUP, ROWS and EMBED_ROWS */

long rollout_lanes(void) { return LANES; }

/* acc[l][j0 + j] = bias[j0 + j] + sum_i x[i][l] panel[i][j0 + j] + sum_i h[l][i] panel[e + i][j0 + j],
 * j < slice, for group rows (both constants where it is inlined: the sums stay in registers): x
 * feature-major (row stride 1, feature stride BLOCK), h row-major (row stride hidden, summed over i < k) */
INLINE void gates_slice(float acc[][4 * LANES], long group, long j0, long slice, const float *restrict x, long e,
                        const float *restrict h, long hidden, long k, const float *restrict panel,
                        const float *restrict bias) {
  float part[2 * GROUP][4 * LANES];
  for (long l = 0; l < group; l++)
#pragma omp simd
    for (long j = 0; j < slice; j++) part[l][j] = bias[j0 + j];
  for (long i = 0; i < e; i++)
    for (long l = 0; l < group; l++) {
      const float v = x[i * BLOCK + l];
#pragma omp simd
      for (long j = 0; j < slice; j++) part[l][j] += v * panel[i * 4 * LANES + j0 + j];
    }
  panel += e * 4 * LANES;
  for (long i = 0; i < k; i++)
    for (long l = 0; l < group; l++) {
      const float v = h[l * hidden + i];
#pragma omp simd
      for (long j = 0; j < slice; j++) part[l][j] += v * panel[i * 4 * LANES + j0 + j];
    }
  for (long l = 0; l < group; l++)
#pragma omp simd
    for (long j = 0; j < slice; j++) acc[l][j0 + j] = part[l][j];
}

/* The action embedding of BLOCK rows' inputs a into x, feature-major (e, BLOCK): LANES rows at a time
 * across a vector, so that the e sums of a row group are e registers (at e = 16) and the second
 * layer's weights are broadcast. a: (f, BLOCK), each step's f inputs (f = 1: the scaled turn, the
 * same sums in the same order as embed_rows; f = 4: the path features); w1: (f, e) as (in, out). */
INLINE void embed_block(const float *restrict a, long f, float *restrict x, long e, const float *restrict w1,
                        const float *restrict b1, const float *restrict w2t, const float *restrict b2) {
  for (long r = 0; r < BLOCK; r += LANES) {
    float acc[MAX_EMBEDDING][LANES];
    for (long j = 0; j < e; j++)
#pragma omp simd
      for (long v = 0; v < LANES; v++) acc[j][v] = b2[j];
    for (long i = 0; i < e; i++) {
      float hid[LANES];
#pragma omp simd
      for (long v = 0; v < LANES; v++) hid[v] = a[r + v] * w1[i] + b1[i];
      for (long q = 1; q < f; q++)
#pragma omp simd
        for (long v = 0; v < LANES; v++) hid[v] += a[q * BLOCK + r + v] * w1[q * e + i];
#pragma omp simd
      for (long v = 0; v < LANES; v++) hid[v] = relu(hid[v]);
      for (long j = 0; j < e; j++)
#pragma omp simd
        for (long v = 0; v < LANES; v++) acc[j][v] += hid[v] * w2t[i * e + j];
    }
    for (long j = 0; j < e; j++)
#pragma omp simd
      for (long v = 0; v < LANES; v++) x[j * BLOCK + r + v] = relu(acc[j][v]);
  }
}

/* The cell on one panel's accumulators, as in lstm_step: c_prev (row stride c_stride, 0: c0 for
 * every row) -> c (row stride hidden), h (row stride h_stride). */
INLINE void cell_group(float acc[][4 * LANES], long group, const float *c_prev, long c_stride, float *c,
                       long hidden, float *restrict h, long h_stride) {
  for (long l = 0; l < group; l++) {
    const float *cp = c_prev + l * c_stride;
#pragma omp simd
    for (long j = 0; j < LANES; j++) {
      float ni, di, nf, df, no, dn, ng, dg, nt, dt;
      sigmoid_fraction(acc[l][j], &ni, &di);
      sigmoid_fraction(acc[l][LANES + j], &nf, &df);
      sigmoid_fraction(acc[l][2 * LANES + j], &no, &dn);
      tanh_fraction(acc[l][3 * LANES + j], &ng, &dg);
      const float cn = (nf * cp[j] * di * dg + ni * ng * df) / (df * di * dg);
      tanh_fraction(cn, &nt, &dt);
      c[l * hidden + j] = cn;
      h[l * h_stride + j] = no * nt / (dn * dt);
    }
  }
}

/* actions: the embedding's f inputs of (row r, step k) at actions[r * a_row + k * a_step + q], q < f
 * (the scaled turn a / TURN_LIMIT, or the path features: land/model.py action_inputs); logits (r, k)
 * at logits[r * l_row + k * l_step]; c0: (hidden); panels: (hidden / LANES, e + hidden, 4 LANES);
 * bias, bias0: (hidden / LANES, 4 LANES); hidden padded, units the real count (the head reads units
 * of h); the embedding's and the head's weights as embed_actions and lstm_step take them, the first
 * layer's as (f, e); by_halves: the gates two at a time (see above). */
void lstm_rollout(long by_halves, const float *restrict actions, long a_row, long a_step, long f,
                  float *restrict logits, long l_row, long l_step, long rows, long horizon, long e, long hidden,
                  long units, long mid,
                  const float *restrict c0, const float *restrict panels, const float *restrict bias,
                  const float *restrict bias0, const float *restrict ew1, const float *restrict eb1,
                  const float *restrict ew2t, const float *restrict eb2, const float *restrict hw1t,
                  const float *restrict hb1, const float *restrict hw2, const float *restrict hb2) {
  const long blocks = (rows + BLOCK - 1) / BLOCK, panel = (e + hidden) * 4 * LANES;
  const long group = by_halves ? 2 * GROUP : GROUP;
#pragma omp parallel for schedule(static)
  for (long b = 0; b < blocks; b++) {
    const long r0 = b * BLOCK, n = rows - r0 < BLOCK ? rows - r0 : BLOCK;
    /* this step's x (feature-major), h_(k-1) and h_k (alternating), c; rows past n have action 0 */
    float x[e][BLOCK], h[2][BLOCK][hidden], c[BLOCK][hidden], a[f][BLOCK], out[BLOCK];
    for (long k = 0; k < horizon; k++) {
      float(*cur)[hidden] = h[k & 1], (*next)[hidden] = h[(k + 1) & 1];
      for (long q = 0; q < f; q++)
        for (long r = 0; r < BLOCK; r++) a[q][r] = r < n ? actions[(r0 + r) * a_row + k * a_step + q] : 0.0f;
      if (e == 16 && f == 1)  /* constant sizes, for the compiler to unroll */
        embed_block(&a[0][0], 1, &x[0][0], 16, ew1, eb1, ew2t, eb2);
      else if (e == 16 && f == 4)
        embed_block(&a[0][0], 4, &x[0][0], 16, ew1, eb1, ew2t, eb2);
      else
        embed_block(&a[0][0], f, &x[0][0], e, ew1, eb1, ew2t, eb2);
      for (long u = 0; u < hidden / LANES; u++)
        for (long g = 0; g < BLOCK; g += group) {
          float acc[2 * GROUP][4 * LANES];  /* step 0: x alone, h0's share is in bias0 */
          const float *pu = panels + u * panel, *bu = (k ? bias : bias0) + u * 4 * LANES;
          if (by_halves) {  /* constant arguments in each branch: the sums stay in registers */
            gates_slice(acc, 2 * GROUP, 0, 2 * LANES, &x[0][g], e, &cur[g][0], hidden, k ? hidden : 0, pu, bu);
            gates_slice(acc, 2 * GROUP, 2 * LANES, 2 * LANES, &x[0][g], e, &cur[g][0], hidden, k ? hidden : 0,
                        pu, bu);
          } else {
            gates_slice(acc, GROUP, 0, 4 * LANES, &x[0][g], e, &cur[g][0], hidden, k ? hidden : 0, pu, bu);
          }
          cell_group(acc, group, k ? &c[g][u * LANES] : c0 + u * LANES, k ? hidden : 0, &c[g][u * LANES],
                     hidden, &next[g][u * LANES], hidden);
        }
      for (long g = 0; g < BLOCK; g += ROWS) {
        const float *hs[ROWS];
        for (long l = 0; l < ROWS; l++) hs[l] = &next[g + l][0];
        if (units == 64 && mid == 32)
          head_rows(hs, ROWS, out + g, 64, 32, hw1t, hb1, hw2, hb2[0]);
        else
          head_rows(hs, ROWS, out + g, units, mid, hw1t, hb1, hw2, hb2[0]);
      }
      for (long r = 0; r < n; r++) logits[(r0 + r) * l_row + k * l_step] = out[r];
    }
  }
}
