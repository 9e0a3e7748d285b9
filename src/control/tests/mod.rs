mod design_model;
