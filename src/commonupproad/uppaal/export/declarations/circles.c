// ---------------------------------------------------------------- the paper's two-circle collision test
// (geometry/circles.py: paper_circle_radius, paper_circle_centres, paper_check_collision; names as in the
// paper's models).  Rectangles as the paper's integers: centre (cm), orientation (0.01 rad), length, width (cm).

// the radius (cm) of the two circles approximating an l_cm x w_cm rectangle (-1 if degenerate)
int32_t compute_approximating_circle_radius(const int32_t l_cm, const int32_t w_cm) {
    double length = l_cm / 100.0, width = w_cm / 100.0;
    double square_length, diagonal, approx;
    if (length <= 0 || width <= 0) return -1;
    if (fabs(length) < 1e-6 && fabs(width) < 1e-6) return 0;
    square_length = length / 3.0;
    diagonal = sqrt((square_length / 2.0) * (square_length / 2.0) + (width / 2.0) * (width / 2.0));
    approx = round(diagonal * 10.0) / 10.0 + 0.1;   // C round: halves away from zero
    return fint(approx * 100.0);
}

// the two circle centres (cm), front first
void circle_centres(const int32_t px, const int32_t py, const int32_t po, const int32_t pl, const int32_t pw,
                    int32_t &ccx[2], int32_t &ccy[2]) {
    double dc = (compute_approximating_circle_radius(pl, pw) / 100.0) / 2.0;
    double cx = px / 100.0, cy = py / 100.0, o = po / 100.0;
    ccx[0] = fint((cx + (dc / 2.0) * cos(o)) * 100.0);
    ccy[0] = fint((cy + (dc / 2.0) * sin(o)) * 100.0);
    ccx[1] = fint((cx - (dc / 2.0) * cos(o)) * 100.0);
    ccy[1] = fint((cy - (dc / 2.0) * sin(o)) * 100.0);
}

// check_collision: some pair of the two rectangles' circle centres is nearer than threshold (cm)
bool circles_meet(int32_t &ax[2], int32_t &ay[2], int32_t &bx[2], int32_t &by[2], const double threshold) {
    double dx, dy;
    int i, j;
    for (i = 0; i < 2; i++) {
        for (j = 0; j < 2; j++) {
            dx = ax[i] - bx[j];
            dy = ay[i] - by[j];
            if (threshold > sqrt(dx * dx + dy * dy)) return true;
        }
    }
    return false;
}
