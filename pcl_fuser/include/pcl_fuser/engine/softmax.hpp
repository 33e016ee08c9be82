#pragma once
// One step of the blockwise online softmax (attention over one key block), with AVX-512 and AVX2
// paths chosen at run time like the GEMM (same switch: PCL_FUSER_GEMM_KERNEL=avx2|eigen caps it). exp is the attention's dominant non-GEMM cost: ~N^2 evaluations per head in the global blocks.

namespace pcl_fuser::engine {

/// For each row r of the scores S[rows x cols] (row stride ld), with running row_max / row_sum:
///   m = max(row_max[r], scale * max_j S[r][j]);  correction[r] = exp(row_max[r] - m);
///   S[r][j] = exp(scale * S[r][j] - m);  row_sum[r] = row_sum[r] * correction[r] + sum_j S[r][j];
///   row_max[r] = m.
/// row_max may start at -inf (then correction is 0). scale must be > 0.
void online_softmax_block(float* S, int rows, int cols, int ld, float scale, float* row_max, float* row_sum,
                          float* correction);

namespace detail {
void online_softmax_block_portable(float* S, int rows, int cols, int ld, float scale, float* row_max,
                                   float* row_sum, float* correction);
/// Returns false (and does nothing) where the AVX2 path is unavailable or switched off.
bool online_softmax_block_avx2(float* S, int rows, int cols, int ld, float scale, float* row_max, float* row_sum,
                               float* correction);
/// Returns false (and does nothing) where the AVX-512 path is unavailable or switched off.
bool online_softmax_block_avx512(float* S, int rows, int cols, int ld, float scale, float* row_max,
                                 float* row_sum, float* correction);
}  // namespace detail

}  // namespace pcl_fuser::engine
