// Monomial-to-Bernstein weights on [0, 1]: a polynomial e(u) = sum_k e_k u^k of degree n has the
// Bernstein coefficients beta_i = sum_{k <= i} C(i, k) / C(n, k) e_k, and (convex-hull property)
// its values on [0, 1] lie between the smallest and the largest of them. Shared by Algorithm 1's
// bounds (scalar and batched) and the near ball.
//
// Example:
//   double beta_2 = 0;
//   for (int k = 0; k <= 2; ++k) beta_2 += kBernsteinWeight5[2][k] * e[k];
#pragma once

namespace rapidplan {

// Degree 5 (positions, distances to a plane).
inline constexpr double kBernsteinWeight5[6][6] = {
    {1, 0, 0, 0, 0, 0},
    {1, 1.0 / 5, 0, 0, 0, 0},
    {1, 2.0 / 5, 1.0 / 10, 0, 0, 0},
    {1, 3.0 / 5, 3.0 / 10, 1.0 / 10, 0, 0},
    {1, 4.0 / 5, 6.0 / 10, 4.0 / 10, 1.0 / 5, 0},
    {1, 1, 1, 1, 1, 1},
};

// Degree 4 (their derivatives).
inline constexpr double kBernsteinWeight4[5][5] = {
    {1, 0, 0, 0, 0},
    {1, 1.0 / 4, 0, 0, 0},
    {1, 2.0 / 4, 1.0 / 6, 0, 0},
    {1, 3.0 / 4, 3.0 / 6, 1.0 / 4, 0},
    {1, 1, 1, 1, 1},
};

}  // namespace rapidplan
