
// ---------------------------------------------------------------- continuous time (geometry.swept)
// swept._cross
double cross3(const double ox, const double oy, const double ax, const double ay, const double bx, const double by) {
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox);
}

// swept.swept_hulls for one pair: the hull of rectangles c0 and c1 (counter-clockwise, collinear points
// dropped) into hx, hy (rows past the count repeat the last vertex); returns the vertex count
int hull_of_rects(double &c0x[MAXV], double &c0y[MAXV], double &c1x[MAXV], double &c1y[MAXV],
                  double &hx[MAXV], double &hy[MAXV]) {
    double px[8], py[8], sx[9], sy[9];
    int order[8];
    int i, j, a, b, m = 0, lower, ii, p, r;
    bool moving;
    for (i = 0; i < 4; i++) {
        px[i] = c0x[i]; py[i] = c0y[i];
        px[4 + i] = c1x[i]; py[4 + i] = c1y[i];
    }
    for (i = 0; i < 8; i++) order[i] = i;
    for (i = 1; i < 8; i++) {
        j = i;
        moving = true;
        while (j > 0 && moving) {
            a = order[j - 1];
            b = order[j];
            if (px[a] > px[b] || (px[a] == px[b] && py[a] > py[b])) {
                order[j - 1] = b;
                order[j] = a;
                j--;
            } else {
                moving = false;
            }
        }
    }
    for (ii = 0; ii < 8; ii++) {
        p = order[ii];
        while (m >= 2 && cross3(sx[m - 2], sy[m - 2], sx[m - 1], sy[m - 1], px[p], py[p]) <= 0.0) m--;
        sx[m] = px[p]; sy[m] = py[p];
        m++;
    }
    lower = m + 1;
    for (ii = 6; ii >= 0; ii--) {
        p = order[ii];
        while (m >= lower && cross3(sx[m - 2], sy[m - 2], sx[m - 1], sy[m - 1], px[p], py[p]) <= 0.0) m--;
        sx[m] = px[p]; sy[m] = py[p];
        m++;
    }
    m--;
    if (m < 1) m = 1;
    for (i = 0; i < MAXV; i++) {
        if (i < m) r = i; else r = m - 1;
        hx[i] = sx[r]; hy[i] = sy[r];
    }
    return m;
}

// swept.convex_within: true unless convex a (ka) and convex b (kb) are provably more than dist apart
bool convex_within(double &ax[MAXV], double &ay[MAXV], const int ka, double &bx[MAXV], double &by[MAXV],
                   const int kb, const double dist) {
    double lim = dist + SAT_TOL;
    double g = -DBL_MAX, d2;
    if (ka <= 0 || kb <= 0) return false;
    if (ka >= 3) g = fmax(g, gap_normals(ax, ay, ka, bx, by, kb));
    if (kb >= 3) g = fmax(g, gap_normals(bx, by, kb, ax, ay, ka));
    if (g > lim) return false;
    if (g <= 0.0 || ka < 3 || kb < 3) return true;
    d2 = fmin(vertex_edge_d2(ax, ay, ka, bx, by, kb), vertex_edge_d2(bx, by, kb, ax, ay, ka));
    return !(d2 > lim * lim);
}

// SweptObstacleTable.collide (swept.swept_collide): the swept ego area (hull grown by e) against the
// swept pieces of interval [T0 + i, T0 + i + 1]
bool collide_swept(const int i, double &hx[MAXV], double &hy[MAXV], const int k, const double e) {
    double rx0 = DBL_MAX, ry0 = DBL_MAX, rx1 = -DBL_MAX, ry1 = -DBL_MAX;
    double px[MAXV], py[MAXV];
    int p, j;
    if (i < 0 || i >= NTS) return false;
    for (j = 0; j < k; j++) {
        rx0 = fmin(rx0, hx[j]); rx1 = fmax(rx1, hx[j]);
        ry0 = fmin(ry0, hy[j]); ry1 = fmax(ry1, hy[j]);
    }
    if (!(rx0 == rx0 && rx1 == rx1 && ry0 == ry0 && ry1 == ry1 && e == e)) return true;
    for (p = SW_OFF[i]; p < SW_OFF[i + 1]; p++) {
        if (SW_N[p] > 0 && !(rx0 - e > SW_BOX[p][2] || rx1 + e < SW_BOX[p][0] || ry0 - e > SW_BOX[p][3]
                             || ry1 + e < SW_BOX[p][1])) {
            for (j = 0; j < MAXV; j++) {
                px[j] = SW_X[p][j];
                py[j] = SW_Y[p][j];
            }
            if (convex_within(hx, hy, k, px, py, SW_N[p], MARGIN + e + SW_GROW[p])) return true;
        }
    }
    return false;
}

// road_index._segment_gap for a convex polygon of k vertices
double segment_gap_k(double &cx[MAXV], double &cy[MAXV], const int kk, const double xa, const double ya,
                     const double xb, const double yb, const double rxmin, const double rymin, const double rxmax,
                     const double rymax, double &nx[MAXV], double &ny[MAXV], double &rmin[MAXV], double &rmax[MAXV],
                     const int na) {
    double g = fmax(fmax(fmin(xa, xb) - rxmax, rxmin - fmax(xa, xb)), fmax(fmin(ya, yb) - rymax, rymin - fmax(ya, yb)));
    double da, db, ex, ey, ln, ax, ay, s, lo, hi, d;
    int a, k;
    for (a = 0; a < na; a++) {
        da = xa * nx[a] + ya * ny[a];
        db = xb * nx[a] + yb * ny[a];
        g = fmax(g, fmax(fmin(da, db) - rmax[a], rmin[a] - fmax(da, db)));
    }
    ex = xb - xa;
    ey = yb - ya;
    ln = sqrt(ex * ex + ey * ey);
    if (ln > 0.0) {
        ax = -ey / ln;
        ay = ex / ln;
        s = xa * ax + ya * ay;
        lo = DBL_MAX; hi = -DBL_MAX;
        for (k = 0; k < kk; k++) {
            d = cx[k] * ax + cy[k] * ay;
            lo = fmin(lo, d); hi = fmax(hi, d);
        }
        g = fmax(g, fmax(s - hi, lo - s));
    }
    return g;
}

// road_index.polys_on_road: the convex polygon (k vertices) grown by grow is covered by the drivable area
bool on_road_poly(double &cx[MAXV], double &cy[MAXV], const int k, const double grow) {
    double rxmin = DBL_MAX, rxmax = -DBL_MAX, rymin = DBL_MAX, rymax = -DBL_MAX;
    double nx[MAXV], ny[MAXV], rmin[MAXV], rmax[MAXV];
    double ex, ey, ln, ax, ay, lo, hi, d, mx = 0.0, my = 0.0, xa, ya, yb, xi, lim;
    int na = 0, q, e, e2, j;
    bool inside = false;
    if (!(k >= 3 && grow >= 0.0)) return false;
    for (q = 0; q < k; q++) {
        if (!(cx[q] == cx[q] && cy[q] == cy[q])) return false;
        rxmin = fmin(rxmin, cx[q]); rxmax = fmax(rxmax, cx[q]);
        rymin = fmin(rymin, cy[q]); rymax = fmax(rymax, cy[q]);
    }
    if (!(rxmin - grow >= ROAD_BOUNDS[0] && rymin - grow >= ROAD_BOUNDS[1] && rxmax + grow <= ROAD_BOUNDS[2]
          && rymax + grow <= ROAD_BOUNDS[3])) return false;
    // road_index._poly_setup
    for (e = 0; e < k; e++) {
        if (e + 1 < k) e2 = e + 1; else e2 = 0;
        ex = cx[e2] - cx[e];
        ey = cy[e2] - cy[e];
        ln = sqrt(ex * ex + ey * ey);
        if (ln != 0.0) {
            ax = -ey / ln;
            ay = ex / ln;
            lo = DBL_MAX; hi = -DBL_MAX;
            for (j = 0; j < k; j++) {
                d = cx[j] * ax + cy[j] * ay;
                lo = fmin(lo, d); hi = fmax(hi, d);
            }
            nx[na] = ax; ny[na] = ay; rmin[na] = lo; rmax[na] = hi;
            na++;
        }
    }
    lim = ROAD_TOL + grow;
    for (e = 0; e < NSEG; e++) {
        if (segment_gap_k(cx, cy, k, SEG[e][0], SEG[e][1], SEG[e][2], SEG[e][3], rxmin, rymin, rxmax, rymax,
                          nx, ny, rmin, rmax, na) <= lim) return false;
    }
    for (q = 0; q < k; q++) {
        mx += cx[q];
        my += cy[q];
    }
    mx = mx / k;
    my = my / k;
    for (e = 0; e < NSEG; e++) {
        ya = SEG[e][1];
        yb = SEG[e][3];
        if ((ya > my) != (yb > my)) {
            xa = SEG[e][0];
            xi = xa + (my - ya) * (SEG[e][2] - xa) / (yb - ya);
            if (xi > mx) inside = !inside;
        }
    }
    return inside;
}

// @chord_bound
// TimedGame.successors (continuous): offroad / collide of the swept ego area over [T0 + i, T0 + i + 1]
void check_swept(const int i, const int a, double &s0[NE], double &s1[NE], bool &fo, bool &fc) {
    double c0x[MAXV], c0y[MAXV], c1x[MAXV], c1y[MAXV], hx[MAXV], hy[MAXV];
    double e = chord_bound(a, s0, s1);
    int k;
    rect_corners(s0[0], s0[1], s0[POSE_TH], EGO_LEN, EGO_WID, c0x, c0y);
    rect_corners(s1[0], s1[1], s1[POSE_TH], EGO_LEN, EGO_WID, c1x, c1y);
    k = hull_of_rects(c0x, c0y, c1x, c1y, hx, hy);
    fo = !on_road_poly(hx, hy, k, e);
    fc = collide_swept(i, hx, hy, k, e);
}
