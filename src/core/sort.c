/* sort.c - index sorting without allocation (qsort may allocate). */
#include "core.h"

static void sift_down(int *idx, int start, int end, sf_index_less less, const void *ctx)
{
    int root = start;
    while (2 * root + 1 <= end) {
        int child = 2 * root + 1, swap = root;
        if (less(ctx, idx[swap], idx[child])) swap = child;
        if (child + 1 <= end && less(ctx, idx[swap], idx[child + 1])) swap = child + 1;
        if (swap == root) return;
        { int t = idx[root]; idx[root] = idx[swap]; idx[swap] = t; }
        root = swap;
    }
}

void sf_sort_indices(int *idx, int n, sf_index_less less, const void *ctx)
{
    int i, end;
    for (i = 0; i < n; ++i) idx[i] = i;
    /* heapsort: O(n log n) comparisons, no recursion, no scratch */
    for (i = n / 2 - 1; i >= 0; --i) sift_down(idx, i, n - 1, less, ctx);
    for (end = n - 1; end > 0; --end) {
        int t = idx[0]; idx[0] = idx[end]; idx[end] = t;
        sift_down(idx, 0, end - 1, less, ctx);
    }
}
