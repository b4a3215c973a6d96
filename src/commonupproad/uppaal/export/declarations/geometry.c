
// ---------------------------------------------------------------- geometry (metres, doubles)
// geometry.corners.vehicle_corners: rear-right, front-right, front-left, rear-left
void rect_corners(const double x, const double y, const double th, const double len, const double wid,
                  double &cx[MAXV], double &cy[MAXV]) {
    double c = cos(th), s = sin(th);
    double hl = 0.5 * len, hw = 0.5 * wid;
    double lx, ly;
    int k;
    for (k = 0; k < 4; k++) {
        if (k == 0 || k == 3) lx = -hl; else lx = hl;
        if (k == 0 || k == 1) ly = -hw; else ly = hw;
        cx[k] = x + c * lx - s * ly;
        cy[k] = y + s * lx + c * ly;
    }
}

// sat._max_gap_on_normals: largest separation of a and b over the unit edge normals of a
double gap_normals(double &ax[MAXV], double &ay[MAXV], const int ka, double &bx[MAXV], double &by[MAXV],
                   const int kb) {
    double best = -DBL_MAX;
    double ex, ey, ln, nx, ny, alo, ahi, blo, bhi, d;
    int e, e2, j;
    for (e = 0; e < ka; e++) {
        if (e + 1 < ka) e2 = e + 1; else e2 = 0;
        ex = ax[e2] - ax[e];
        ey = ay[e2] - ay[e];
        ln = sqrt(ex * ex + ey * ey);
        if (ln != 0.0) {
            nx = -ey / ln;
            ny = ex / ln;
            alo = DBL_MAX; ahi = -DBL_MAX;
            for (j = 0; j < ka; j++) {
                d = ax[j] * nx + ay[j] * ny;
                alo = fmin(alo, d); ahi = fmax(ahi, d);
            }
            blo = DBL_MAX; bhi = -DBL_MAX;
            for (j = 0; j < kb; j++) {
                d = bx[j] * nx + by[j] * ny;
                blo = fmin(blo, d); bhi = fmax(bhi, d);
            }
            best = fmax(best, fmax(blo - ahi, alo - bhi));
        }
    }
    return best;
}

// sat._point_segment_dist2
double pseg_d2(const double px, const double py, const double ax, const double ay, const double bx,
               const double by) {
    double dx = bx - ax, dy = by - ay;
    double ll = dx * dx + dy * dy;
    double u = 0.0, qx, qy;
    if (ll > 0.0) {
        u = ((px - ax) * dx + (py - ay) * dy) / ll;
        u = fmin(fmax(u, 0.0), 1.0);
    }
    qx = ax + u * dx - px;
    qy = ay + u * dy - py;
    return qx * qx + qy * qy;
}

// sat._vertex_edge_dist2: least squared distance from a vertex of a to an edge of b
double vertex_edge_d2(double &ax[MAXV], double &ay[MAXV], const int ka, double &bx[MAXV], double &by[MAXV],
                      const int kb) {
    double best = DBL_MAX;
    int j, e, e2;
    for (j = 0; j < ka; j++) {
        for (e = 0; e < kb; e++) {
            if (e + 1 < kb) e2 = e + 1; else e2 = 0;
            best = fmin(best, pseg_d2(ax[j], ay[j], bx[e], by[e], bx[e2], by[e2]));
        }
    }
    return best;
}

// sat.convex_overlap: true ("collision") unless rect r and convex piece p are provably > margin apart
bool convex_overlap(double &rx[MAXV], double &ry[MAXV], double &px[MAXV], double &py[MAXV], const int k,
                    const double margin) {
    double lim = margin + SAT_TOL;
    double g, d2;
    if (k <= 0) return false;
    g = fmax(gap_normals(rx, ry, 4, px, py, k), gap_normals(px, py, k, rx, ry, 4));
    if (g > lim) return false;
    if (g <= 0.0) return true;
    d2 = fmin(vertex_edge_d2(rx, ry, 4, px, py, k), vertex_edge_d2(px, py, k, rx, ry, 4));
    return !(d2 > lim * lim);
}

// road_index._segment_gap: largest SAT separation between segment (a, b) and the filled rectangle
double segment_gap(double &cx[MAXV], double &cy[MAXV], const double xa, const double ya, const double xb,
                   const double yb, const double rxmin, const double rymin, const double rxmax,
                   const double rymax, double &nx[4], double &ny[4], double &rmin[4], double &rmax[4],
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
        for (k = 0; k < 4; k++) {
            d = cx[k] * ax + cy[k] * ay;
            lo = fmin(lo, d); hi = fmax(hi, d);
        }
        g = fmax(g, fmax(s - hi, lo - s));
    }
    return g;
}

// road_index.rects_on_road: the rectangle is covered by the drivable area.  The grid of the engine
// only skips segments that cannot meet the rectangle; here every segment is tested, then (no segment
// within ROAD_TOL) the rectangle is wholly inside or outside: the even-odd parity of its centre.
bool on_road(double &cx[MAXV], double &cy[MAXV]) {
    double rxmin = fmin(fmin(cx[0], cx[1]), fmin(cx[2], cx[3]));
    double rxmax = fmax(fmax(cx[0], cx[1]), fmax(cx[2], cx[3]));
    double rymin = fmin(fmin(cy[0], cy[1]), fmin(cy[2], cy[3]));
    double rymax = fmax(fmax(cy[0], cy[1]), fmax(cy[2], cy[3]));
    double nx[4], ny[4], rmin[4], rmax[4];
    double ex, ey, ln, ax, ay, lo, hi, d, mx, my, xa, ya, yb, xi;
    int na = 0, k, k2, j, e;
    bool inside = false;
    if (!(rxmin >= ROAD_BOUNDS[0] && rymin >= ROAD_BOUNDS[1] && rxmax <= ROAD_BOUNDS[2] && rymax <= ROAD_BOUNDS[3]))
        return false;
    // road_index._rect_setup
    for (k = 0; k < 4; k++) {
        k2 = (k + 1) % 4;
        ex = cx[k2] - cx[k];
        ey = cy[k2] - cy[k];
        ln = sqrt(ex * ex + ey * ey);
        if (ln != 0.0) {
            ax = -ey / ln;
            ay = ex / ln;
            lo = DBL_MAX; hi = -DBL_MAX;
            for (j = 0; j < 4; j++) {
                d = cx[j] * ax + cy[j] * ay;
                lo = fmin(lo, d); hi = fmax(hi, d);
            }
            nx[na] = ax; ny[na] = ay; rmin[na] = lo; rmax[na] = hi;
            na++;
        }
    }
    for (e = 0; e < NSEG; e++) {
        if (segment_gap(cx, cy, SEG[e][0], SEG[e][1], SEG[e][2], SEG[e][3], rxmin, rymin, rxmax, rymax,
                        nx, ny, rmin, rmax, na) <= ROAD_TOL) return false;
    }
    mx = 0.25 * (cx[0] + cx[1] + cx[2] + cx[3]);
    my = 0.25 * (cy[0] + cy[1] + cy[2] + cy[3]);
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

// ObstacleTable.collide (sat.rects_collide): the rectangle against the pieces at time step T0 + i
bool collide_table(const int i, double &cx[MAXV], double &cy[MAXV]) {
    double rx0 = fmin(fmin(cx[0], cx[1]), fmin(cx[2], cx[3]));
    double rx1 = fmax(fmax(cx[0], cx[1]), fmax(cx[2], cx[3]));
    double ry0 = fmin(fmin(cy[0], cy[1]), fmin(cy[2], cy[3]));
    double ry1 = fmax(fmax(cy[0], cy[1]), fmax(cy[2], cy[3]));
    double px[MAXV], py[MAXV];
    int p, j;
    if (i < 0 || i >= NT) return false;
    if (!(rx0 == rx0 && rx1 == rx1 && ry0 == ry0 && ry1 == ry1)) return true;
    for (p = OBS_OFF[i]; p < OBS_OFF[i + 1]; p++) {
        if (OBS_N[p] > 0 && !(rx0 > OBS_BOX[p][2] || rx1 < OBS_BOX[p][0] || ry0 > OBS_BOX[p][3] || ry1 < OBS_BOX[p][1])) {
            for (j = 0; j < MAXV; j++) {
                px[j] = OBS_X[p][j];
                py[j] = OBS_Y[p][j];
            }
            if (convex_overlap(cx, cy, px, py, OBS_N[p], MARGIN)) return true;
        }
    }
    return false;
}

// ObstacleTable.collide_circles (circles.circles_collide): the ego's cover circles against the pieces'
// bounding circles at time step T0 + i
bool collide_circles(const int i, const double x, const double y, const double th) {
    double c = cos(th), s = sin(th);
    double ox[NCOVER], oy[NCOVER];
    double rr, r2, dx, dy;
    int p, j;
    if (i < 0 || i >= NT) return false;
    for (j = 0; j < NCOVER; j++) {
        ox[j] = x + c * COVER_OFF[j];
        oy[j] = y + s * COVER_OFF[j];
    }
    for (p = OBS_OFF[i]; p < OBS_OFF[i + 1]; p++) {
        rr = COVER_R + OBS_CIRC[p][2] + MARGIN;
        r2 = rr * rr;
        for (j = 0; j < NCOVER; j++) {
            dx = ox[j] - OBS_CIRC[p][0];
            dy = oy[j] - OBS_CIRC[p][1];
            if (dx * dx + dy * dy < r2) return true;
        }
    }
    return false;
}

// point in a closed polygon given by its boundary segments E[e0 .. e0 + ne - 1] (shapely intersects_xy)
bool orient_zero_on(const double x1, const double y1, const double x2, const double y2, const double px,
                    const double py) {
    return (x2 - x1) * (py - y1) - (y2 - y1) * (px - x1) == 0.0 && fmin(x1, x2) <= px && px <= fmax(x1, x2)
           && fmin(y1, y2) <= py && py <= fmax(y1, y2);
}
