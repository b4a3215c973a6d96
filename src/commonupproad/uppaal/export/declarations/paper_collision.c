
// ---------------------------------------------------------------- the paper's collision test (game/predicates.py)
int32_t cm_of(const double v) { return fint(floor(v * 100.0 + 0.5)); }   // predicates._cm

// #include "circles.c"

// _paper_collide: the ego (metres) against the obstacles' paper rectangles at time step T0 + i
bool collide_paper(const int i, const double x, const double y, const double th) {
    int32_t ex[2], ey[2], ox[2], oy[2];
    int32_t xi = cm_of(x), yi = cm_of(y);
    double reach = 0.5 * (compute_approximating_circle_radius(EGO_L, EGO_W) / 2.0) + 2.0, far;
    int r;
    bool done = false;
    if (i < 0 || i >= NT) return false;
    for (r = 0; r < MAXO; r++) {
        if (PREC[i][r][3] != ABSENT) {
            far = THRESHOLD_CM + reach + (0.5 * (compute_approximating_circle_radius(PREC[i][r][3], PREC[i][r][4]) / 2.0) + 2.0);
            if (!(abs(xi - PREC[i][r][0]) > far || abs(yi - PREC[i][r][1]) > far)) {
                if (!done) {
                    circle_centres(xi, yi, cm_of(th), EGO_L, EGO_W, ex, ey);
                    done = true;
                }
                circle_centres(PREC[i][r][0], PREC[i][r][1], PREC[i][r][2], PREC[i][r][3], PREC[i][r][4], ox, oy);
                if (circles_meet(ex, ey, ox, oy, THRESHOLD_CM)) return true;
            }
        }
    }
    return false;
}

// _rect_params + paper_check_collision: two rectangles given by their corners
void rect_params_cm(double &cx[MAXV], double &cy[MAXV], int32_t &p[5]) {
    double mx = 0.25 * (cx[0] + cx[1] + cx[2] + cx[3]);
    double my = 0.25 * (cy[0] + cy[1] + cy[2] + cy[3]);
    double lx = cx[1] - cx[0], ly = cy[1] - cy[0];
    double wx = cx[3] - cx[0], wy = cy[3] - cy[0];
    p[0] = cm_of(mx); p[1] = cm_of(my); p[2] = cm_of(atan2(ly, lx));
    p[3] = cm_of(sqrt(lx * lx + ly * ly)); p[4] = cm_of(sqrt(wx * wx + wy * wy));
}

bool pairwise_paper(double &ax[MAXV], double &ay[MAXV], double &bx[MAXV], double &by[MAXV]) {
    int32_t a[5], b[5], ex[2], ey[2], ox[2], oy[2];
    rect_params_cm(ax, ay, a);
    rect_params_cm(bx, by, b);
    circle_centres(a[0], a[1], a[2], a[3], a[4], ex, ey);
    circle_centres(b[0], b[1], b[2], b[3], b[4], ox, oy);
    return circles_meet(ex, ey, ox, oy, THRESHOLD_CM);
}
